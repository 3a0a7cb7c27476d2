"""Measure the dashboard with a real browser connected (not a test: prints numbers).

    python tests/browser/measure_dashboard.py --window 20 --rounds 3

Runs `ism-lab serve`'s default setup (open, 4 robots, ISM-Shared, the real PPO
defaults) in this process and alternates windows of `--window` seconds with no
browser and with one headless Chromium connected, `--rounds` times, so a drift in
the machine's load hits both alike. Before and after, headless
`ism-lab bench train --seconds <window>` for the reference throughput.

Per window: the trainer's agent steps/s (between update boundaries), the CPU the
trainer, this process (the dashboard server) and Chromium used, and, with the browser,
what the browser's main thread received per second: scene frames that move the robots
and ISM heatmap refreshes (counted by wrapping the page's Worker, which is where
viser's websocket lives).
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(REPO))

from tests.browser.conftest import CHROMIUM, CHROMIUM_ARGS, VIEWPORT  # noqa: E402
from tests.dashboard_helpers import free_port, wait_for  # noqa: E402

# Runs in the page before viser's code: every message batch the websocket worker hands
# to the main thread is timestamped by what it updates.
COUNTER = """
(() => {
  window.__scene = []; window.__ism = []; window.__ismIds = [];
  const Orig = window.Worker;
  window.Worker = function (...a) {
    const w = new Orig(...a);
    w.addEventListener('message', (ev) => {
      const d = ev.data;
      if (!d || d.type !== 'message_batch') return;
      const t = performance.now();
      let robots = false, ism = false;
      for (const m of d.messages) {
        if (m.type === 'SceneNodeUpdateMessage' && m.name === '/robots' && m.updates && 'batched_positions' in m.updates) robots = true;
        if (m.type === 'GuiUpdateMessage' && window.__ismIds.includes(m.uuid)) ism = true;
      }
      if (robots) window.__scene.push(t);
      if (ism) window.__ism.push(t);
    });
    return w;
  };
})();
"""
TICK = os.sysconf("SC_CLK_TCK")


def cpu_seconds(pid: int) -> float:
    with open(f"/proc/{pid}/stat") as f:
        fields = f.read().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / TICK


def chromium_cpu() -> float:
    """CPU seconds of the Chromium processes this script started (renderer, GPU,
    browser): descendants of this process, so other people's browsers do not count."""
    parent: dict[int, int] = {}
    comm: dict[int, str] = {}
    for pid in filter(str.isdigit, os.listdir("/proc")):
        try:
            with open(f"/proc/{pid}/stat") as f:
                head, tail = f.read().rsplit(")", 1)
            parent[int(pid)] = int(tail.split()[1])
            comm[int(pid)] = head.split("(", 1)[1]
        except (OSError, IndexError, ValueError):
            continue
    mine, me = 0.0, os.getpid()
    for pid, name in comm.items():
        p, hops = pid, 0
        while p not in (0, 1, me) and hops < 64:
            p, hops = parent.get(p, 0), hops + 1
        if p == me and name.startswith("chrom"):
            try:
                mine += cpu_seconds(pid)
            except OSError:
                pass
    return mine


def bench(seconds: float) -> float:
    out = subprocess.run([sys.executable, "-m", "ism_lab", "bench", "train", "--seconds", str(seconds), "--json"],
                         cwd=REPO, capture_output=True, text=True, check=True).stdout
    return json.loads(out.strip().splitlines()[-1])["agent_steps_per_s"]


def chromium_path(nice: int) -> str:
    """Chromium itself, or a wrapper that starts it at a lower CPU priority (a stand-in
    for a browser on another computer: here it shares the trainer's two cores)."""
    if not nice:
        return CHROMIUM
    wrapper = Path(tempfile.mkdtemp()) / "chromium-nice"
    wrapper.write_text(f'#!/bin/sh\nexec nice -n {nice} {CHROMIUM} "$@"\n')
    wrapper.chmod(0o755)
    return str(wrapper)


class WireClient:
    """A viewer without rendering: speaks viser's websocket protocol and counts the
    frames that move the robots. Stands in for a browser on another computer (here a
    software-WebGL Chromium would also take the trainer's cores)."""

    def __init__(self, url: str) -> None:
        import asyncio
        import threading

        import viser

        self.frames = 0
        self._stop = False
        self._url, self._proto = url.replace("http", "ws"), f"viser-v{viser.__version__}"
        self._thread = threading.Thread(target=lambda: asyncio.run(self._run()), daemon=True)
        self._thread.start()

    async def _run(self) -> None:
        import asyncio

        import websockets

        async with websockets.connect(self._url, subprotocols=[self._proto], max_size=None) as ws:
            while not self._stop:
                try:
                    msg = await asyncio.wait_for(ws.recv(), 0.5)
                except asyncio.TimeoutError:
                    continue
                if isinstance(msg, bytes) and self._moves_robots(msg):
                    self.frames += 1

    @staticmethod
    def _moves_robots(frame: bytes) -> bool:
        """viser 1.1 wire format: [u64 size][u64 compressed size][zstd msgpack][buffers];
        the node names live in the msgpack part."""
        import zstandard

        size, csize = int.from_bytes(frame[:8], "little"), int.from_bytes(frame[8:16], "little")
        head = zstandard.ZstdDecompressor().decompress(frame[16:16 + csize], max_output_size=size)
        return b"/robots" in head and b"batched_positions" in head

    def close(self) -> None:
        self._stop = True
        self._thread.join(5)


def measure(window: float, rounds: int, nice: int, wire: bool = False, overrides: dict | None = None) -> list[dict]:
    from playwright.sync_api import sync_playwright

    from ism_lab.dashboard.server import Dashboard
    from ism_lab.dashboard.settings import load_dashboard_config

    rows = []
    with tempfile.TemporaryDirectory() as tmp, sync_playwright() as p:
        dash = Dashboard(load_dashboard_config(overrides={"runs_dir": tmp, **(overrides or {})}), port=free_port()).start()
        chromium = p.chromium.launch(executable_path=chromium_path(nice), args=CHROMIUM_ARGS)
        try:
            status = lambda: dict(dash.trainers.info["shared"].status)
            wait_for(lambda: status().get("steps", 0) > 0, timeout=300, what="the first update")
            trainer_pid = dash.trainers.procs["shared"].process.pid
            for r in range(rounds):
                for with_browser in (False, True):
                    page = client = None
                    if with_browser and wire:
                        client = WireClient(dash.url)
                        time.sleep(2)
                        client.frames = 0
                    elif with_browser:
                        ctx = chromium.new_context(viewport=VIEWPORT)
                        ctx.add_init_script(COUNTER)
                        page = ctx.new_page()
                        page.goto(dash.url)
                        page.get_by_text("Connecting...").wait_for(state="detached", timeout=60_000)
                        ids = [h._impl.uuid for h in (dash.ism_panel.global_img, dash.ism_panel.shared_img)]
                        page.evaluate(f"window.__ismIds = {json.dumps(ids)}")
                        time.sleep(2)  # past the initial scene replay
                        page.evaluate("window.__scene = []; window.__ism = []")
                    # start and end at update boundaries (the status after an update)
                    s0 = status()
                    first = wait_for(lambda: status() if status()["steps"] > s0["steps"] else None, 300, 0.02)
                    t0, c0 = time.monotonic(), (cpu_seconds(trainer_pid), time.process_time(), chromium_cpu())
                    browser_t0 = page.evaluate("performance.now()") if page else 0
                    time.sleep(window)
                    s1 = status()
                    last = wait_for(lambda: status() if status()["steps"] > s1["steps"] else None, 300, 0.02)
                    el = time.monotonic() - t0
                    c1 = (cpu_seconds(trainer_pid), time.process_time(), chromium_cpu())
                    row = {"round": r, "browser": with_browser,
                           "train_steps_per_s": round((last["steps"] - first["steps"]) /
                                                      (last["wall_time"] - first["wall_time"]), 1),
                           "trainer_cpu": round((c1[0] - c0[0]) / el, 2),
                           "server_cpu": round((c1[1] - c0[1]) / el, 2),
                           "chromium_cpu": round((c1[2] - c0[2]) / el, 2),
                           "server_scene_rate": round(dash.scene_rate, 1)}
                    if client:
                        row["browser_scene_updates_per_s"] = round(client.frames / el, 1)
                        row["browser_ism_updates_per_s"] = None
                        client.close()
                    if page:
                        span = (page.evaluate("performance.now()") - browser_t0) / 1000
                        row["browser_scene_updates_per_s"] = round(page.evaluate("window.__scene.length") / span, 1)
                        row["browser_ism_updates_per_s"] = round(page.evaluate("window.__ism.length") / span, 1)
                        page.context.close()
                    rows.append(row)
                    print(json.dumps(row), flush=True)
        finally:
            chromium.close()
            dash.stop()
    return rows


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--window", type=float, default=20.0, help="seconds per window (default 20)")
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--nice-browser", type=int, default=0, metavar="N",
                    help="run Chromium at nice N (default 0: same priority as the trainer)")
    ap.add_argument("--no-bench", action="store_true", help="skip the headless reference runs")
    ap.add_argument("--wire-client", action="store_true",
                    help="connect a non-rendering websocket client instead of Chromium (a remote browser)")
    ap.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                    help="override a dashboard setting (static_configs/dashboard.yaml), e.g. scene_hz=20")
    args = ap.parse_args()
    from ism_lab.config import parse_set_option
    overrides = parse_set_option(args.set)
    before = None if args.no_bench else bench(args.window)
    if before:
        print(f"headless bench train: {before:.0f} agent steps/s", flush=True)
    rows = measure(args.window, args.rounds, args.nice_browser, args.wire_client, overrides)
    after = None if args.no_bench else bench(args.window)
    if after:
        print(f"headless bench train again: {after:.0f} agent steps/s", flush=True)
    def med(browser: bool, key: str) -> float:
        vals = [r[key] for r in rows if r["browser"] == browser and r.get(key) is not None]
        return statistics.median(vals) if vals else float("nan")

    on, off = med(True, "train_steps_per_s"), med(False, "train_steps_per_s")
    print(f"median train steps/s: no browser {off:.0f}, one viewer {on:.0f} ({on / off:.0%}); "
          f"the viewer received {med(True, 'browser_scene_updates_per_s'):.1f} scene and "
          f"{med(True, 'browser_ism_updates_per_s'):.1f} ISM updates/s; Chromium used "
          f"{med(True, 'chromium_cpu'):.2f} cores, the dashboard server {med(True, 'server_cpu'):.2f}")
    if before and after:
        print(f"one browser vs headless bench (mean of before/after): {on / ((before + after) / 2):.0%}")


if __name__ == "__main__":
    main()
