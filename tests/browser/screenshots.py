"""Take the README's dashboard screenshots (not a test).

    python tests/browser/screenshots.py [--seconds 150]

Starts the dashboard with all three modes training (so Fig. 3 has three curves) in
the office layout with the ISM-Shared packages overlay on, waits, and writes
docs/dashboard.png (everything), docs/dashboard_ism.png (the ISM panel) and
docs/dashboard_plots.png (the plots).
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(REPO))

from tests.browser.conftest import CHROMIUM, CHROMIUM_ARGS, VIEWPORT  # noqa: E402
from tests.dashboard_helpers import free_port, wait_for  # noqa: E402


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--seconds", type=float, default=150.0, help="training time before the pictures")
    args = ap.parse_args()
    from playwright.sync_api import sync_playwright

    from ism_lab.dashboard.server import Dashboard
    from ism_lab.dashboard.settings import load_dashboard_config

    docs = REPO / "docs"
    with tempfile.TemporaryDirectory() as tmp:
        cfg = load_dashboard_config(overrides={"runs_dir": tmp, "train_all_modes": True, "layout": "office",
                                               "start_modes": ["local", "global", "shared"]})
        dash = Dashboard(cfg, port=free_port()).start()
        try:
            dash.submit("overlay", value="shared")
            wait_for(lambda: all(dash.history.modes[m].series("avg_reward")[0].size >= 2
                                 for m in ("local", "global", "shared")), timeout=args.seconds * 4,
                     every=1.0, what="reward points for every mode")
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
                page.screenshot(path=str(docs / "dashboard_ism.png"),
                                clip={"x": x0, "y": 0, "width": 404 - x0, "height": 690})
                page.get_by_role("tab", name="Plots").click()
                page.wait_for_timeout(2500)
                page.screenshot(path=str(docs / "dashboard_plots.png"),
                                clip={"x": x0, "y": 0, "width": 404 - x0, "height": VIEWPORT["height"]})
                browser.close()
        finally:
            dash.stop()
    print("wrote docs/dashboard.png, docs/dashboard_ism.png, docs/dashboard_plots.png")


if __name__ == "__main__":
    main()
