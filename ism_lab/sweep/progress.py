"""Progress of a sweep: which tasks are done, running and waiting, and an ETA.

Pure bookkeeping (the driver feeds it the tasks' events and a clock), so the status line
and the ETA can be tested without running anything.

ETA: every unfinished task still owes its remaining training steps at the per-trial
training speed seen so far (median over trials) plus an evaluation of the median length
seen so far; that work is shared by the task slots (CPUs / CPUs per task). Until the
first evaluation has finished its length is unknown, and the line says so.
"""

from __future__ import annotations

from typing import Callable

import math
import statistics
import time
from dataclasses import dataclass, field

WAITING, RUNNING, DONE, FAILED, SKIPPED = "waiting", "running", "done", "failed", "skipped"
SHOW_RUNNING = 4  # running tasks named on the line (a cluster may run hundreds)


@dataclass
class TaskState:
    name: str
    kind: str  # "trial" | "baseline"
    steps_total: int = 0  # training steps this task must reach (0: no training)
    steps_start: int = 0  # steps already done when the task was submitted (resume)
    state: str = WAITING
    steps: int = 0
    phase: str = ""
    eval_done: int = 0
    eval_total: int = 0
    started: float | None = None
    train_started: tuple[float, int] | None = None  # (time, steps) of the first report
    host: str = ""

    def remaining_steps(self) -> int:
        return max(self.steps_total - max(self.steps, self.steps_start), 0)


def fmt_duration(seconds: float | None) -> str:
    if seconds is None or not math.isfinite(seconds):
        return "?"
    s = int(round(seconds))
    h, rem = divmod(s, 3600)
    m, s = divmod(rem, 60)
    return f"{h}h{m:02d}m" if h else (f"{m}m{s:02d}s" if m else f"{s}s")


def fmt_steps(n: int) -> str:
    if n >= 1_000_000:
        return f"{n / 1e6:.2f}M".replace(".00M", "M")
    if n >= 10_000:
        return f"{n / 1e3:.0f}k"
    return str(n)


@dataclass
class Progress:
    slots: int = 1
    clock: Callable[[], float] = time.monotonic
    tasks: dict[str, TaskState] = field(default_factory=dict)
    train_rates: list[float] = field(default_factory=list)  # steps/s of finished trainings
    eval_times: dict[str, list[float]] = field(default_factory=dict)  # kind -> seconds

    def add(self, name: str, kind: str, steps_total: int = 0, steps_start: int = 0, skipped: bool = False):
        self.tasks[name] = TaskState(
            name, kind, steps_total, steps_start, SKIPPED if skipped else WAITING, steps=steps_start
        )

    # ---------------------------------------------------------------- events
    def update(self, name: str, event: dict) -> bool:
        """Apply one event of a task; True when its state changed (worth a line)."""
        t = self.tasks[name]
        kind = event.get("event")
        now = self.clock()
        if kind == "started":
            t.state, t.started, t.host = RUNNING, now, event.get("host", "")
            return True
        if kind in ("progress", "files"):
            if event.get("phase", "train") == "train" and "steps" in event:
                t.steps = int(event["steps"])
                if t.train_started is None:
                    t.train_started = (now, t.steps)
                t.phase = "train"
            elif event.get("phase") == "eval":
                changed = t.phase != "eval"
                t.phase, t.eval_done, t.eval_total = "eval", event["done"], event["total"]
                return changed
            return False
        if kind == "finished":
            t.state = DONE
            if event.get("train_s") and t.steps_total > t.steps_start:
                self.train_rates.append((t.steps_total - t.steps_start) / event["train_s"])
            if event.get("eval_s"):
                self.eval_times.setdefault(t.kind, []).append(event["eval_s"])
            t.steps = max(t.steps, t.steps_total)
            return True
        if kind == "failed":
            t.state = FAILED
            return True
        return False

    # ---------------------------------------------------------------- estimates
    def _rate(self) -> float | None:
        """Training steps per second of one trial: finished ones, else the running ones."""
        rates = list(self.train_rates)
        if not rates:
            now = self.clock()
            for t in self.tasks.values():
                if t.state == RUNNING and t.train_started and t.steps > t.train_started[1] and now > t.train_started[0]:
                    rates.append((t.steps - t.train_started[1]) / (now - t.train_started[0]))
        return statistics.median(rates) if rates else None

    def eta(self) -> tuple[float | None, bool]:
        """(seconds left, whether evaluation time is included for every task)."""
        open_tasks = [t for t in self.tasks.values() if t.state in (WAITING, RUNNING)]
        if not open_tasks:
            return 0.0, True
        rate = self._rate()
        work, complete = 0.0, True
        for t in open_tasks:
            if t.remaining_steps() > 0:
                if rate is None:
                    return None, False
                work += t.remaining_steps() / rate
            times = self.eval_times.get(t.kind)
            if times:
                left = 1.0 - (t.eval_done / t.eval_total if t.phase == "eval" and t.eval_total else 0.0)
                work += statistics.median(times) * left
            else:
                complete = False
        return work / max(1, min(self.slots, len(open_tasks))), complete

    # ---------------------------------------------------------------- the line
    def counts(self) -> dict[str, int]:
        out = {s: 0 for s in (DONE, SKIPPED, RUNNING, WAITING, FAILED)}
        for t in self.tasks.values():
            out[t.state] += 1
        return out

    def line(self) -> str:
        c = self.counts()
        total = len(self.tasks)
        finished = c[DONE] + c[SKIPPED]
        parts = [f"done {finished}/{total}" + (f" ({c[SKIPPED]} from before)" if c[SKIPPED] else "")]
        running = [t for t in self.tasks.values() if t.state == RUNNING]
        if running:
            shown = []
            for t in running:
                if t.phase == "eval":
                    shown.append(f"{t.name} eval {t.eval_done}/{t.eval_total}")
                elif t.steps_total:
                    shown.append(f"{t.name} {fmt_steps(t.steps)}/{fmt_steps(t.steps_total)}")
                else:
                    shown.append(t.name)
            more = f", {len(shown) - SHOW_RUNNING} more" if len(shown) > SHOW_RUNNING else ""
            parts.append(f"running {len(running)}: " + ", ".join(shown[:SHOW_RUNNING]) + more)
        else:
            parts.append("running 0")
        parts.append(f"waiting {c[WAITING]}")
        if c[FAILED]:
            parts.append(f"failed {c[FAILED]}")
        seconds, complete = self.eta()
        if c[WAITING] or c[RUNNING]:
            parts.append(f"ETA {fmt_duration(seconds)}" + ("" if complete or seconds is None else " + evaluation"))
        return " | ".join(parts)
