"""`ism-lab bench dashboard`: training throughput of `ism-lab serve` with and without a
viewer connected, against headless `ism-lab bench train`.

Runs the dashboard's default setup (open, 4 robots, ISM-Shared, the real PPO defaults)
in this process and alternates windows of `--window` seconds with no viewer and with
one, `--rounds` times, so a drift in the machine's load hits both alike. Headless
`ism-lab bench train` runs before and after for the reference.

The viewer is a real headless Chromium page (`--viewer chromium`, software WebGL on
this machine's cores) or a websocket client in a process of its own that receives and
decodes everything a browser would but draws nothing (`--viewer wire`: a browser on
another computer). Per window: the trainer's agent steps/s between update boundaries;
the CPU of the trainer, this server and the viewer; and what the viewer received per
second (scene frames that move the robots; ISM heatmap refreshes for Chromium).
"""

from __future__ import annotations

import json
import multiprocessing as mp
import os
import statistics
import subprocess
import sys
import tempfile
import time
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from playwright.sync_api import ViewportSize

TICK = os.sysconf("SC_CLK_TCK") if hasattr(os, "sysconf") else 100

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


def add_dashboard_bench_args(p) -> None:
    p.add_argument("--window", type=float, default=20.0, metavar="S", help="seconds per window (default 20)")
    p.add_argument(
        "--rounds",
        type=int,
        default=3,
        metavar="N",
        help="pairs of windows, without and then with a viewer (default 3)",
    )
    p.add_argument(
        "--viewer",
        choices=("chromium", "wire"),
        default="chromium",
        help="chromium: a headless Chromium page on this machine (default); wire: a non-rendering "
        "websocket client, like a browser on another computer",
    )
    p.add_argument("--viewport", default="1600x1000", metavar="WxH", help="Chromium's window size (default 1600x1000)")
    p.add_argument("--no-reference", action="store_true", help="skip the headless `bench train` runs")
    p.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        dest="set_items",
        help="a dashboard setting (static_configs/dashboard.yaml), e.g. scene_hz=20",
    )
    p.add_argument("--json", metavar="FILE", help="also write the windows and the summary as JSON")


def cpu_seconds(pid: int) -> float:
    with open(f"/proc/{pid}/stat") as f:
        fields = f.read().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / TICK


def descendants_cpu(root: int, name_prefix: str) -> float:
    """CPU seconds of the processes below `root` whose name starts with `name_prefix`
    (the Chromium this bench started, not other people's browsers)."""
    parent: dict[int, int] = {}
    comm: dict[int, str] = {}
    for entry in filter(str.isdigit, os.listdir("/proc")):
        try:
            with open(f"/proc/{entry}/stat") as f:
                head, tail = f.read().rsplit(")", 1)
            parent[int(entry)] = int(tail.split()[1])
            comm[int(entry)] = head.split("(", 1)[1]
        except (OSError, IndexError, ValueError):
            continue
    total = 0.0
    for pid, name in comm.items():
        p, hops = pid, 0
        while p not in (0, 1, root) and hops < 64:
            p, hops = parent.get(p, 0), hops + 1
        if p == root and name.startswith(name_prefix):
            try:
                total += cpu_seconds(pid)
            except OSError:
                pass
    return total


def headless_reference(seconds: float) -> float:
    out = subprocess.run(
        [sys.executable, "-m", "ism_lab", "bench", "train", "--seconds", str(seconds), "--json"],
        capture_output=True,
        text=True,
        check=True,
    ).stdout
    return json.loads(out.strip().splitlines()[-1])["agent_steps_per_s"]


# ----------------------------------------------------------------------------- wire viewer


def _wire_viewer(url: str, frames, stop) -> None:
    """Speaks viser's websocket protocol and counts the frames that move the robots.
    viser 1.1 frames: [u64 size][u64 compressed size][zstd msgpack][buffers]; the node
    names are in the msgpack part, so every frame is decompressed as a browser would."""
    import asyncio

    import viser
    import websockets
    import zstandard
    from websockets.typing import Subprotocol

    unzip = zstandard.ZstdDecompressor()

    async def run() -> None:
        async with websockets.connect(
            url.replace("http", "ws"), subprotocols=[Subprotocol(f"viser-v{viser.__version__}")], max_size=None
        ) as ws:
            while not stop.is_set():
                try:
                    msg = await asyncio.wait_for(ws.recv(), 0.5)
                except asyncio.TimeoutError:
                    continue
                if isinstance(msg, bytes):
                    size, csize = int.from_bytes(msg[:8], "little"), int.from_bytes(msg[8:16], "little")
                    head = unzip.decompress(msg[16 : 16 + csize], max_output_size=size)
                    if b"/robots" in head and b"batched_positions" in head:
                        with frames.get_lock():
                            frames.value += 1

    asyncio.run(run())


class WireViewer:
    def __init__(self, url: str) -> None:
        ctx = mp.get_context("spawn")
        self.frames, self.stop = ctx.Value("l", 0), ctx.Event()
        self.process = ctx.Process(target=_wire_viewer, args=(url, self.frames, self.stop), daemon=True)
        self.process.start()

    def cpu(self) -> float:
        assert self.process.pid is not None  # started in __init__
        return cpu_seconds(self.process.pid)

    def close(self) -> None:
        self.stop.set()
        self.process.join(10)
        if self.process.is_alive():
            self.process.terminate()


# ----------------------------------------------------------------------------- windows


def measure(window: float, rounds: int, viewer: str, viewport: ViewportSize, overrides: dict, log=print) -> list[dict]:
    from ism_lab.dashboard.server import Dashboard
    from ism_lab.dashboard.settings import load_dashboard_config
    from ism_lab.bench.headless_browser import CHROMIUM_ARGS, chromium_path, free_port, wait_for

    rows: list[dict] = []
    with tempfile.TemporaryDirectory() as tmp:
        cfg = load_dashboard_config(overrides={"runs_dir": tmp, "target_steps": 10**12, **overrides})
        dash = Dashboard(cfg, port=free_port()).start()
        playwright = browser = None
        try:
            if viewer == "chromium":
                from playwright.sync_api import sync_playwright

                playwright = sync_playwright().start()
                browser = playwright.chromium.launch(executable_path=chromium_path(), args=CHROMIUM_ARGS)
            mode = cfg.mode
            status = lambda: dict(dash.trainers.info[mode].status)  # noqa: E731
            wait_for(lambda: status().get("steps", 0) > 0, 300, what="the first update")
            trainer_pid = dash.trainers.procs[mode].process.pid
            assert trainer_pid is not None  # the trainer is running: it made an update
            for r in range(rounds):
                for connected in (False, True):
                    page = wire = None
                    if connected and viewer == "wire":
                        wire = WireViewer(dash.url)
                        # connected (its start, spawned, can take far more than 2 s on a
                        # loaded machine), then past the initial scene replay
                        wait_for(
                            lambda w=wire: w.frames.value > 0 or not w.process.is_alive(),
                            120,
                            0.05,
                            "the wire viewer's first scene update",
                        )
                        if not wire.process.is_alive():
                            raise RuntimeError(f"the wire viewer ended (exit code {wire.process.exitcode})")
                        time.sleep(2)
                        wire.frames.value = 0
                    elif connected:
                        assert browser is not None  # viewer chromium: launched above
                        ctx = browser.new_context(viewport=viewport)
                        ctx.add_init_script(COUNTER)
                        page = ctx.new_page()
                        page.goto(dash.url)
                        page.get_by_text("Connecting...").wait_for(state="detached", timeout=120_000)
                        ids = [h._impl.uuid for h in (dash.ism_panel.global_img, dash.ism_panel.shared_img)]
                        page.evaluate(f"window.__ismIds = {json.dumps(ids)}")
                        time.sleep(2)
                        page.evaluate("window.__scene = []; window.__ism = []")
                    viewer_cpu = wire.cpu if wire else lambda: descendants_cpu(os.getpid(), "chrom")
                    # from one update boundary to another (the status sent after an update)
                    s0 = status()
                    first = wait_for(
                        lambda s0=s0: status() if status()["steps"] > s0["steps"] else None,
                        300,
                        0.02,
                        "a trainer update",
                    )
                    t0, c0 = time.monotonic(), (cpu_seconds(trainer_pid), time.process_time(), viewer_cpu())
                    page_t0 = page.evaluate("performance.now()") if page else 0.0
                    time.sleep(window)
                    s1 = status()
                    last = wait_for(
                        lambda s1=s1: status() if status()["steps"] > s1["steps"] else None,
                        300,
                        0.02,
                        "a trainer update",
                    )
                    el = time.monotonic() - t0
                    c1 = (cpu_seconds(trainer_pid), time.process_time(), viewer_cpu())
                    row = {
                        "round": r,
                        "viewer": viewer if connected else None,
                        "train_steps_per_s": round(
                            (last["steps"] - first["steps"]) / (last["wall_time"] - first["wall_time"]), 1
                        ),
                        "trainer_cpu": round((c1[0] - c0[0]) / el, 2),
                        "server_cpu": round((c1[1] - c0[1]) / el, 2),
                        "viewer_cpu": round((c1[2] - c0[2]) / el, 2) if connected else 0.0,
                        "server_scene_rate": round(dash.scene_rate, 1),
                    }
                    if wire:
                        row["viewer_scene_updates_per_s"] = round(wire.frames.value / el, 1)
                        wire.close()
                    if page:
                        span = (page.evaluate("performance.now()") - page_t0) / 1000
                        row["viewer_scene_updates_per_s"] = round(page.evaluate("window.__scene.length") / span, 1)
                        row["viewer_ism_updates_per_s"] = round(page.evaluate("window.__ism.length") / span, 1)
                        page.context.close()
                    rows.append(row)
                    log(json.dumps(row))
        finally:
            if browser:
                browser.close()
            if playwright:
                playwright.stop()
            dash.stop()
    return rows


def summarise(rows: list[dict], reference: list[float]) -> dict:
    def med(connected: bool, key: str) -> float | None:
        vals = [r[key] for r in rows if (r["viewer"] is not None) == connected and r.get(key) is not None]
        return round(statistics.median(vals), 2) if vals else None

    on, off = med(True, "train_steps_per_s"), med(False, "train_steps_per_s")
    out = {
        "viewer": next((r["viewer"] for r in rows if r["viewer"]), None),
        "no_viewer_steps_per_s": off,
        "one_viewer_steps_per_s": on,
        "one_viewer_vs_no_viewer": round(on / off, 3) if on and off else None,
        "viewer_scene_updates_per_s": med(True, "viewer_scene_updates_per_s"),
        "viewer_ism_updates_per_s": med(True, "viewer_ism_updates_per_s"),
        "viewer_cpu": med(True, "viewer_cpu"),
        "server_cpu": med(True, "server_cpu"),
        "trainer_cpu_with_viewer": med(True, "trainer_cpu"),
    }
    if reference:
        ref = statistics.mean(reference)
        out.update(headless_steps_per_s=round(ref, 1), one_viewer_vs_headless=round(on / ref, 3) if on else None)
    return out


def run_dashboard_bench(args) -> int:
    from ism_lab.config import parse_set_option
    from ism_lab.errors import UserError
    from ism_lab.bench.headless_browser import require_playwright_and_chromium

    if args.window <= 0 or args.rounds < 1:
        raise UserError("--window must be positive and --rounds at least 1")
    try:
        w, h = (int(v) for v in args.viewport.lower().split("x"))
    except ValueError:
        raise UserError(f"--viewport {args.viewport!r}: expected WIDTHxHEIGHT, e.g. 1600x1000") from None
    if args.viewer == "chromium":
        require_playwright_and_chromium("bench dashboard --viewer chromium")
    overrides = parse_set_option(args.set_items)
    reference = [] if args.no_reference else [headless_reference(args.window)]
    if reference:
        print(f"headless bench train: {reference[0]:.0f} agent steps/s", flush=True)
    rows = measure(
        args.window, args.rounds, args.viewer, {"width": w, "height": h}, overrides, log=lambda s: print(s, flush=True)
    )
    if not args.no_reference:
        reference.append(headless_reference(args.window))
        print(f"headless bench train again: {reference[1]:.0f} agent steps/s", flush=True)
    s = summarise(rows, reference)
    print(
        f"median train steps/s: no viewer {s['no_viewer_steps_per_s']:.0f}, one {s['viewer']} viewer "
        f"{s['one_viewer_steps_per_s']:.0f} ({s['one_viewer_vs_no_viewer']:.0%} of no viewer); the viewer "
        f"received {s['viewer_scene_updates_per_s']} scene updates/s and used {s['viewer_cpu']} cores, "
        f"the dashboard server {s['server_cpu']}"
    )
    if reference:
        print(f"one viewer vs headless bench train (mean of before and after): {s['one_viewer_vs_headless']:.0%}")
    if args.json:
        with open(args.json, "w") as f:
            json.dump({"windows": rows, "summary": s}, f, indent=2)
    return 0
