"""Figures from run folders: the training curve of SPEC 7 / the paper's Fig. 3."""

from __future__ import annotations

import csv
import math
from pathlib import Path


def _read(metrics_csv: Path) -> dict[str, list[float]]:
    with open(metrics_csv, newline="") as f:
        rows = list(csv.DictReader(f))
    cols: dict[str, list[float]] = {}
    for r in rows:
        for k, v in r.items():
            cols.setdefault(k, []).append(float(v) if v not in ("", None) else math.nan)
    return cols


def change_marks(run_path: Path) -> list[tuple[int, str]]:
    """(step, label) of every change the run's events.jsonl records (a schedule's, the
    dashboard's), for a dotted line on its curve."""
    from ism_lab.interventions.changes import change_from_event
    from ism_lab.rl.runs import read_events

    out = []
    for event in read_events(run_path):
        try:
            change = change_from_event(event)
        except ValueError:
            continue  # a line the lab did not write: no mark rather than no figure
        if change is not None:
            out.append((int(event.get("step", 0)), change.label()))
    return out


def plot_training_curve(
    metrics_csv,
    out_png,
    baselines: dict[str, float] | None = None,
    title: str | None = None,
    episode_length: int | None = None,
) -> Path:
    """Average reward (mean undiscounted robot-episode reward per summary window) against
    agent steps, with optional horizontal baselines, e.g. {"random": -20.5, "greedy": 31.4}
    (per-episode rewards from `ism-lab eval`'s episode_reward). With `episode_length`, a
    dense line of the windows' mean step reward x episode length is drawn too: it tracks
    the same quantity between episode ends, which all worlds reach at the same step.
    Every change of the run (its events.jsonl: a schedule's, the dashboard's) is a dotted
    line with its label."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    cols = _read(Path(metrics_csv))
    if not cols.get("steps"):
        from ism_lab.errors import UserError

        raise UserError(f"{metrics_csv} has no metrics rows to plot")
    steps = cols["steps"]
    fig, ax = plt.subplots(figsize=(7, 4), dpi=120)
    pts = [(s, r) for s, r in zip(steps, cols.get("avg_reward", [])) if math.isfinite(r)]
    if pts:
        ax.plot([p[0] for p in pts], [p[1] for p in pts], "o-", color="C0", ms=3, label="average reward (trained)")
    if episode_length and "step_reward" in cols:
        dense = [(s, r * episode_length) for s, r in zip(steps, cols["step_reward"]) if math.isfinite(r)]
        ax.plot(
            [p[0] for p in dense],
            [p[1] for p in dense],
            "-",
            color="C0",
            alpha=0.3,
            lw=1,
            label=f"step reward x {episode_length}",
        )
    for i, (name, value) in enumerate((baselines or {}).items()):
        ax.axhline(value, ls="--", color=f"C{i + 1}", lw=1, label=f"{name} ({value:.1f})")
    for step, label in change_marks(Path(metrics_csv).parent):
        ax.axvline(step, color="0.5", lw=0.8, ls=":")
        ax.annotate(
            label, (step, 1.0), xycoords=("data", "axes fraction"), rotation=90, va="top", ha="right", fontsize=6
        )
    ax.set_xlabel("agent steps (robot decisions)")
    ax.set_ylabel("average episode reward per robot")
    ax.set_title(title or Path(metrics_csv).parent.name)
    ax.grid(alpha=0.3)
    ax.legend(loc="best", fontsize=8)
    fig.tight_layout()
    out = Path(out_png)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out)
    plt.close(fig)
    return out
