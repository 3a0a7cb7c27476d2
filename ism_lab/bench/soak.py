"""`ism-lab soak`: the dashboard server with training, under browser clients that
connect, act and disconnect, for a bounded time. Reports memory growth of the server and
its trainer processes, errors, and whether training ever stalled.

Clients are real headless Chromium pages (Playwright driving Debian's /usr/bin/chromium)
on 127.0.0.1; each opens the dashboard, does a few things a user does (team size, layout,
watch speed, respawn, a floor click), holds on a while, and closes. A warm-up with the
same churn comes first; growth is what the memory adds after it.
Goal over 30 minutes: memory growth under 50 MB, no errors, training never stalls.
"""

from __future__ import annotations

import json
import os
import random
import shutil
import tempfile
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path

from ism_lab.errors import UserError
from ism_lab.bench.headless_browser import CHROMIUM_ARGS, chromium_path, free_port, require_playwright_and_chromium

STALL_S = 90.0  # training that adds no step for this long has stalled


def memory_by_process(pid: int) -> dict[int, float]:
    """{pid: resident MB} of a process and its descendants, from /proc, leaving out the
    browser side (Playwright's driver and Chromium): the soak measures the server."""
    out, seen, todo = {}, set(), [pid]
    while todo:
        p = todo.pop()
        if p in seen:
            continue
        seen.add(p)
        try:
            cmd = Path(f"/proc/{p}/cmdline").read_bytes().replace(b"\0", b" ")
            if p != pid and (b"playwright" in cmd or b"chromium" in cmd or b"chrome" in cmd):
                continue
            for line in Path(f"/proc/{p}/status").read_text().splitlines():
                if line.startswith("VmRSS:"):
                    out[p] = int(line.split()[1]) / 1024
            for task in Path(f"/proc/{p}/task").iterdir():
                todo.extend(int(k) for k in (task / "children").read_text().split())
        except (FileNotFoundError, ProcessLookupError, PermissionError):
            continue
    return out


@dataclass
class SoakReport:
    seconds: float = 0.0
    clients_opened: int = 0
    clients_closed: int = 0
    actions: int = 0
    memory_start_mb: float = 0.0
    memory_end_mb: float = 0.0
    memory_max_mb: float = 0.0
    memory_growth_mb: float = 0.0
    server_growth_mb: float = 0.0  # the two parts of memory_growth_mb, by the same rule
    trainers_growth_mb: float = 0.0
    steps_start: int = 0
    steps_end: int = 0
    longest_stall_s: float = 0.0
    stalled: bool = False
    server_errors: list = field(default_factory=list)
    client_errors: list = field(default_factory=list)  # errors in the pages' JavaScript
    client_timeouts: list = field(default_factory=list)  # a GUI action that took > 30 s (a loaded machine)
    samples: list = field(default_factory=list)  # (elapsed s, memory MB, of it the server's MB, trainer steps)

    @property
    def ok(self) -> bool:
        return not (self.stalled or self.server_errors or self.client_errors)

    def summary(self) -> str:
        lines = [
            f"soak: {self.seconds:.0f} s, {self.clients_opened} browser clients opened, "
            f"{self.clients_closed} closed, {self.actions} actions",
            f"memory (server + trainers, median of a minute): {self.memory_start_mb:.0f} MB after the "
            f"warm-up -> {self.memory_end_mb:.0f} MB at the end (max {self.memory_max_mb:.0f}); "
            f"growth {self.memory_growth_mb:+.1f} MB (server {self.server_growth_mb:+.1f}, trainers "
            f"{self.trainers_growth_mb:+.1f}; goal < 50 MB over 30 min)",
            f"training: {self.steps_start:,} -> {self.steps_end:,} agent steps; longest gap without "
            f"progress {self.longest_stall_s:.0f} s ({'STALLED' if self.stalled else 'never stalled'})",
            f"errors: {len(self.server_errors)} on the server, {len(self.client_errors)} in the browsers; "
            f"{len(self.client_timeouts)} slow GUI actions (over 30 s)",
        ]
        for e in (self.server_errors + self.client_errors + self.client_timeouts)[:10]:
            lines.append(f"  - {e}")
        lines.append("result: " + ("OK" if self.ok else "FAILED"))
        return "\n".join(lines)


class _Clients:
    """Browser clients that come and go, each doing a few user actions."""

    def __init__(self, browser, url: str, rng: random.Random, report: SoakReport):
        self.browser, self.url, self.rng, self.report = browser, url, rng, report
        self.open: list = []

    def connect(self):
        ctx = self.browser.new_context(viewport={"width": 1280, "height": 800})
        page = ctx.new_page()
        page.on("pageerror", lambda exc: self.report.client_errors.append(f"page error: {exc}"))
        page.goto(self.url)
        page.get_by_text("Connecting...").wait_for(state="detached", timeout=90_000)
        page.get_by_text("ISM Lab").first.wait_for(timeout=60_000)
        self.report.clients_opened += 1
        self.open.append((page, time.monotonic()))
        return page

    def act(self, page) -> None:
        choice = self.rng.randrange(5)
        if choice == 0:
            box = page.get_by_label("Team size", exact=True)
            box.fill(str(self.rng.randint(2, 8)))
            box.press("Enter")
        elif choice == 1:
            self._select(page, "Watch speed", self.rng.choice(["1x", "2x", "4x"]))
        elif choice == 2:  # the button lives in the World tab; come back to Train after
            page.get_by_role("tab", name="World").click()
            page.get_by_role("button", name="Respawn all items").click()
            page.get_by_role("tab", name="Train").click()
        elif choice == 3:
            self._select(page, "Layout", self.rng.choice(["open", "simple walls", "office"]))
        else:
            box = page.locator("canvas").first.bounding_box()
            if box:
                page.mouse.click(
                    box["x"] + box["width"] * self.rng.uniform(0.3, 0.7),
                    box["y"] + box["height"] * self.rng.uniform(0.3, 0.7),
                )
        self.report.actions += 1

    @staticmethod
    def _select(page, label: str, option: str) -> None:
        page.get_by_role("combobox", name=label).click()
        opt = page.get_by_role("option", name=option, exact=False).first
        opt.click(timeout=10_000)

    def close_oldest(self) -> None:
        page, _ = self.open.pop(0)
        page.context.close()
        self.report.clients_closed += 1

    def close_all(self) -> None:
        while self.open:
            self.close_oldest()


def run_soak(
    seconds: float,
    clients: int = 3,
    config: str | None = None,
    experiment: str | None = None,
    hold_s: float = 20.0,
    warmup_s: float = 180.0,
    sample_s: float = 10.0,
    seed: int = 0,
    runs_dir: str | None = None,
    log=print,
) -> SoakReport:
    require_playwright_and_chromium("the soak")
    from playwright.sync_api import Error as PlaywrightError
    from playwright.sync_api import TimeoutError as PlaywrightTimeout
    from playwright.sync_api import sync_playwright

    if seconds <= 0 or clients < 1:
        raise UserError("--minutes must be positive and --clients at least 1")

    from ism_lab.dashboard.server import Dashboard
    from ism_lab.dashboard.settings import load_dashboard_config

    tmp = None
    if runs_dir is None:
        tmp = tempfile.mkdtemp(prefix="ism-lab-soak-")
        runs_dir = tmp
    # Training must outlast the soak: no finishing at the config's target steps.
    overrides = {"runs_dir": runs_dir, "target_steps": 10**12}
    if experiment:
        overrides["experiment"] = experiment
    cfg = load_dashboard_config(config, overrides)
    dash = Dashboard(cfg, host="127.0.0.1", port=free_port()).start()
    report = SoakReport()
    rng = random.Random(seed)
    mode = cfg.mode

    def steps() -> int:
        return int(dash.describe()["trainers"].get(mode, {}).get("steps") or 0)

    start = time.monotonic()
    try:
        with sync_playwright() as p:
            browser = p.chromium.launch(executable_path=chromium_path(), args=CHROMIUM_ARGS)
            pool = _Clients(browser, dash.url, rng, report)
            log(
                f"soak: dashboard at {dash.url}, {clients} clients, {warmup_s:.0f} s of warm-up, then until "
                f"+{seconds + warmup_s:.0f} s"
            )
            last_steps, last_progress, t_sample = 0, start, -1e9
            warm_until = start + warmup_s
            end = None  # set when the warm-up is over

            def churn() -> None:
                """Clients come, act and go, exactly alike in the warm-up and after it."""
                try:
                    if len(pool.open) < clients:
                        pool.connect()
                    for page, _ in list(pool.open):
                        pool.act(page)
                    if pool.open and time.monotonic() - pool.open[0][1] > hold_s:
                        pool.close_oldest()
                except PlaywrightTimeout as exc:
                    report.client_timeouts.append(f"client: {str(exc).splitlines()[0]}")
                except PlaywrightError as exc:
                    report.client_errors.append(f"client: {str(exc).splitlines()[0]}")
                time.sleep(rng.uniform(0.5, 2.0))

            while end is None or time.monotonic() < end:
                churn()
                now = time.monotonic()
                s = steps()
                if s > last_steps:
                    last_steps, last_progress = s, now
                if end is not None:
                    report.longest_stall_s = max(report.longest_stall_s, now - last_progress)
                if now - t_sample >= sample_s:
                    parts = memory_by_process(os.getpid())
                    mem = sum(parts.values())
                    server = parts.get(os.getpid(), 0.0)
                    if end is not None:
                        report.memory_max_mb = max(report.memory_max_mb, mem)
                    report.samples.append((round(now - start, 1), round(mem, 1), round(server, 1), s))
                    t_sample = now
                    log(
                        f"  +{now - start:5.0f} s  memory {mem:6.0f} MB (server {server:.0f}, trainers "
                        f"{mem - server:.0f})  steps {s:,}  clients {len(pool.open)}"
                    )
                # The warm-up (same churn) ends once training runs: every code path has
                # run (updates, metrics rows, a checkpoint, clients coming and going).
                if end is None and now >= warm_until and s > 0:
                    end = now + seconds
                    start_parts = _settled_parts(report.samples, now - start)
                    report.memory_start_mb = start_parts[0]
                    report.memory_max_mb = report.memory_start_mb
                    report.steps_start, last_progress = s, now
                    log(f"  warm-up over: memory {report.memory_start_mb:.0f} MB (median of its last minute)")
                elif end is None and now > warm_until + 600:
                    raise UserError("the soak's trainer made no step in 10 minutes")
            end_parts = _settled_parts(report.samples, time.monotonic() - start)
            report.memory_end_mb = end_parts[0]
            report.server_growth_mb = end_parts[1] - start_parts[1]
            report.trainers_growth_mb = end_parts[2] - start_parts[2]
            pool.close_all()
            browser.close()
        report.memory_growth_mb = report.memory_end_mb - report.memory_start_mb
        report.steps_end = steps()
        report.stalled = report.longest_stall_s > STALL_S or report.steps_end <= report.steps_start
        report.server_errors = list(dash.describe()["errors"])
        report.seconds = time.monotonic() - start - warmup_s
    finally:
        dash.stop()
        if tmp:
            shutil.rmtree(tmp, ignore_errors=True)
    return report


def _settled_parts(samples: list, at: float, span: float = 60.0) -> tuple[float, float, float]:
    """Memory at time `at` (total, server, trainers): each the median of the samples of
    the minute before it. A single reading swings by tens of MB with garbage collection
    and a rollout buffer that may or may not be live; growth is what stays."""
    recent = [(m, srv) for t, m, srv, _ in samples if at - span <= t <= at] or [samples[-1][1:3]]

    def median(values):
        return float(sorted(values)[len(values) // 2])

    return median([m for m, _ in recent]), median([srv for _, srv in recent]), median([m - srv for m, srv in recent])


def write_report(report: SoakReport, path: str | Path) -> None:
    Path(path).write_text(json.dumps({**asdict(report), "ok": report.ok}, indent=2))
