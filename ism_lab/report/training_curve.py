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
    the same quantity between episode ends, which all worlds reach at the same step."""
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
