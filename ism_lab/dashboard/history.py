"""The metrics each mode's trainer has reported, kept in the dashboard for the plots,
the status line and the export. Only the loop thread writes; readers copy."""

from __future__ import annotations

import math
import threading
import time

import numpy as np

from ism_lab.files import finite_number

# One row per summary window of a trainer (a metrics.csv row, renamed by from_metrics).
FIELDS = (
    "step",
    "elapsed",
    "steps_per_s",
    "episodes",
    "avg_reward",
    "packages",
    "trash",
    "policy_loss",
    "value_loss",
    "entropy",
)
MAX_ROWS = 20_000  # about 2e8 steps at one report per 10k steps; then thin out the old half


class ModeHistory:
    def __init__(self) -> None:
        self.rows: list[dict] = []
        self.last: dict = {}
        self.max_reward = -math.inf
        self.max_reward_step: float | None = 0
        self.episodes_total = 0

    def add(self, row: dict) -> None:
        clean = {k: finite_number(row.get(k)) for k in FIELDS}
        self.rows.append(clean)
        self.last = clean
        self.episodes_total += int(clean["episodes"] or 0)
        r = clean["avg_reward"]
        if r is not None and r > self.max_reward:
            self.max_reward, self.max_reward_step = r, clean["step"]
        if len(self.rows) > MAX_ROWS:
            half = len(self.rows) // 2
            self.rows = self.rows[:half:2] + self.rows[half:]

    def series(self, key: str) -> tuple[np.ndarray, np.ndarray]:
        """(steps, values) for the rows where `key` has a value."""
        pts = [(r["step"], r[key]) for r in self.rows if r.get(key) is not None and r.get("step") is not None]
        if not pts:
            return np.zeros(0), np.zeros(0)
        a = np.array(pts, np.float64)
        return a[:, 0], a[:, 1]


# metrics.csv column (ism_lab.rl.runs.METRIC_COLUMNS) -> history field
FROM_METRICS = {
    "steps": "step",
    "wall_time": "elapsed",
    "steps_per_s": "steps_per_s",
    "episodes": "episodes",
    "avg_reward": "avg_reward",
    "packages": "packages",
    "trash_cleaned": "trash",
    "policy_loss": "policy_loss",
    "value_loss": "value_loss",
    "entropy": "entropy",
}


def from_metrics(row: dict) -> dict:
    return {field: row.get(col) for col, field in FROM_METRICS.items()}


class History:
    def __init__(self, modes: tuple[str, ...]) -> None:
        self.modes = {m: ModeHistory() for m in modes}
        self.lock = threading.Lock()  # export reads from a GUI callback thread
        self.started = time.time()

    def add(self, mode: str, row: dict) -> None:
        with self.lock:
            self.modes[mode].add(row)

    def add_metrics(self, mode: str, metrics_row: dict) -> None:
        self.add(mode, from_metrics(metrics_row))

    def replace(self, mode: str, metrics_rows: list[dict]) -> None:
        """A new run (no rows) or a loaded checkpoint (that run's rows up to it)."""
        fresh = ModeHistory()
        for row in metrics_rows:
            fresh.add(from_metrics(row))
        with self.lock:
            self.modes[mode] = fresh

    def table(self) -> list[dict]:
        """One summary row per mode (the export's table and the status panel)."""
        out = []
        with self.lock:
            for mode, h in self.modes.items():
                last = h.last
                out.append(
                    {
                        "mode": mode,
                        "steps": int(last.get("step") or 0),
                        "episodes": h.episodes_total,
                        "avg_reward": last.get("avg_reward"),
                        "max_avg_reward": None if h.max_reward == -math.inf else h.max_reward,
                        "max_avg_reward_step": h.max_reward_step if h.max_reward != -math.inf else None,
                        "packages_per_episode": last.get("packages"),
                        "trash_per_episode": last.get("trash"),
                        "steps_per_s": last.get("steps_per_s"),
                        "elapsed_s": last.get("elapsed"),
                    }
                )
        return out

    def all_rows(self) -> list[dict]:
        with self.lock:
            return [{"mode": m, **r} for m, h in self.modes.items() for r in h.rows]
