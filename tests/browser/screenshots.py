"""Take the dashboard screenshots of README.md and docs/DASHBOARD.md (not a test).

    python tests/browser/screenshots.py [--seconds 150]
    python tests/browser/screenshots.py --theatre [SWEEP_FOLDER]

Starts the dashboard with all three modes training (so Fig. 3 has three curves) in
the office layout with the ISM-Shared packages overlay on, waits, and writes
docs/dashboard.png (everything), docs/dashboard_ism.png (the ISM panel) and
docs/dashboard_plots.png (the plots).

With --theatre: `ism-lab serve --watch` on a sweep output folder (without one, it runs
`ism-lab reproduce --quick --seeds 1` into a temporary folder first, a minute or two),
and writes docs/dashboard_runs.png (the Runs tab, a sweep's policy playing),
docs/dashboard_arena.png (three policies in the arena, its tables filled) and
docs/dashboard_replay.png (a recording of the arena replayed, held at one decision).
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(REPO))

from tests.browser.conftest import CHROMIUM, CHROMIUM_ARGS, VIEWPORT, close_notifications  # noqa: E402
from tests.dashboard_helpers import free_port, settle, wait_for  # noqa: E402


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--seconds", type=float, default=150.0, help="training time before the pictures")
    ap.add_argument(
        "--theatre",
        nargs="?",
        const="",
        metavar="SWEEP",
        help="the theatre's pictures, of this sweep output folder (default: a quick sweep made now)",
    )
    args = ap.parse_args()
    if args.theatre is not None:
        theatre(args.theatre)
        return
    from playwright.sync_api import sync_playwright

    from ism_lab.dashboard.server import Dashboard
    from ism_lab.dashboard.settings import load_dashboard_config

    docs = REPO / "docs"
    with tempfile.TemporaryDirectory() as tmp:
        cfg = load_dashboard_config(
            overrides={
                "runs_dir": tmp,
                "train_all_modes": True,
                "layout": "office",
                "start_modes": ["local", "global", "shared"],
            }
        )
        dash = Dashboard(cfg, port=free_port()).start()
        try:
            dash.submit("overlay", value="shared")
            wait_for(
                lambda: all(
                    dash.history.modes[m].series("avg_reward")[0].size >= 2 for m in ("local", "global", "shared")
                ),
                timeout=args.seconds * 4,
                every=1.0,
                what="reward points for every mode",
            )
            time.sleep(max(0.0, args.seconds - (time.time() - dash.history.started)))
            with sync_playwright() as p:
                browser = p.chromium.launch(executable_path=CHROMIUM, args=CHROMIUM_ARGS)
                page = browser.new_page(viewport=VIEWPORT)
                page.goto(dash.url)
                page.get_by_text("Connecting...").wait_for(state="detached", timeout=60_000)
                page.wait_for_timeout(4000)
                close = page.get_by_text("Software WebGL rendering detected")
                if close.count():  # the browser's own warning; not part of the dashboard
                    page.locator(".mantine-Notification-closeButton").first.click()
                page.wait_for_timeout(1500)
                page.screenshot(path=str(docs / "dashboard.png"))
                # the analysis panel is docked left, 400 px wide
                left = page.get_by_role("tab", name="ISM").bounding_box()
                x0 = max(0.0, left["x"] - 12)
                page.screenshot(
                    path=str(docs / "dashboard_ism.png"), clip={"x": x0, "y": 0, "width": 404 - x0, "height": 690}
                )
                page.get_by_role("tab", name="Plots").click()
                page.wait_for_timeout(2500)
                page.screenshot(
                    path=str(docs / "dashboard_plots.png"),
                    clip={"x": x0, "y": 0, "width": 404 - x0, "height": VIEWPORT["height"]},
                )
                browser.close()
        finally:
            dash.stop()
    print("wrote docs/dashboard.png, docs/dashboard_ism.png, docs/dashboard_plots.png")


def _open(browser, dash):
    page = browser.new_page(viewport=VIEWPORT)
    page.goto(dash.url)
    page.get_by_text("Connecting...").wait_for(state="detached", timeout=60_000)
    page.wait_for_timeout(3000)
    close = page.get_by_text("Software WebGL rendering detected")
    if close.count():  # the browser's own warning; not part of the dashboard
        page.locator(".mantine-Notification-closeButton").first.click()
    return page


def theatre(sweep: str) -> None:
    from playwright.sync_api import sync_playwright

    from ism_lab.dashboard.server import Dashboard
    from ism_lab.dashboard.settings import load_dashboard_config

    docs = REPO / "docs"
    with tempfile.TemporaryDirectory() as tmp:
        if not sweep:
            sweep = str(Path(tmp) / "sweep")
            subprocess.run(
                [sys.executable, "-m", "ism_lab", "reproduce", "--quick", "--seeds", "1", "--out", sweep],
                cwd=REPO,
                check=True,
            )
        cfg = load_dashboard_config(overrides={"runs_dir": str(Path(tmp) / "runs"), "layout": "office"})
        dash = Dashboard(cfg, port=free_port(), watch=[sweep]).start()
        try:
            key = {e.name: e.key for e in dash.catalog}
            with sync_playwright() as p:
                browser = p.chromium.launch(executable_path=CHROMIUM, args=CHROMIUM_ARGS)
                page = _open(browser, dash)
                # 1. the Runs tab: the sweep's policies, one of them playing
                dash.submit("runs_sort", value="score (best first)")
                dash.submit("play", key=key["office_shared_seed0"])
                dash.submit("overlay", value="shared")
                page.get_by_role("tab", name="Runs").click()
                settle(dash, ticks=2)
                page.wait_for_timeout(6000)
                close_notifications(page)
                page.wait_for_timeout(1000)
                page.screenshot(path=str(docs / "dashboard_runs.png"))
                # 2. the arena: three policies on the same world, until the tables fill
                dash.submit("overlay", value=None)
                for name in ("office_local_seed0", "office_shared_seed0", "greedy (office_seed0)"):
                    dash.submit("arena_add", key=key[name])
                dash.submit("arena_start")
                dash.submit("speed", value=16.0)
                page.get_by_role("tab", name="Arena").click()
                wait_for(
                    lambda: dash.arena is not None and len(dash.arena.results()) >= 6,
                    timeout=600,
                    every=0.5,
                    what="two episodes on every floor",
                )
                dash.submit("speed", value=1.0)
                dash.submit("record")
                settle(dash, ticks=2)
                page.wait_for_timeout(12_000)  # a dozen seconds of the arena, recorded
                close_notifications(page)
                page.wait_for_timeout(1000)
                page.screenshot(path=str(docs / "dashboard_arena.png"))
                # 3. the replay of that recording, held at one decision
                dash.submit("record")
                settle(dash, ticks=2)
                dash.submit("replay")
                settle(dash, ticks=2)
                dash.submit("replay_seek", value=min(60, dash.replay.cursor.last))
                dash.submit("arena_ism_floor", value=1)
                page.get_by_role("tab", name="Runs").click()
                settle(dash, ticks=2)
                page.wait_for_timeout(4000)
                close_notifications(page)
                page.wait_for_timeout(1000)
                page.screenshot(path=str(docs / "dashboard_replay.png"))
                browser.close()
        finally:
            dash.stop()
    print("wrote docs/dashboard_runs.png, docs/dashboard_arena.png, docs/dashboard_replay.png")


if __name__ == "__main__":
    main()
