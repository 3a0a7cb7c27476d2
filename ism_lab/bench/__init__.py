"""Benchmarks and the soak: figures printed by `ism-lab bench env|train|dashboard` and
the long run of `ism-lab soak` (never asserted in unit tests).

    env.py               the simulator: agent decisions per second per mode
    train.py             PPO end to end: agent steps per second (and candidate networks)
    dashboard.py         training under `ism-lab serve` with a viewer, against headless
    soak.py              the dashboard under browser clients for a while: memory, errors, stalls
    headless_browser.py  Chromium through Playwright, a free port, polling (shared with the tests)

They sit above the dashboard, since two of them drive it; nothing below imports them.
"""
