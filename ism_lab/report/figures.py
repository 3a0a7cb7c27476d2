"""The report's figures, like the paper's: Fig. 3 (training curves, one panel per layout,
one line per mode, mean over seeds with a t band) and Fig. 4 (average score per
robot by team size)."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from ism_lab.methods import METHODS
from ism_lab.report.data import METHOD_NAMES, SweepData
from ism_lab.report.stats import mean_ci

COLORS = {**{name: m.colour for name, m in METHODS.items()}, "random": "0.6", "greedy": "0.35"}


def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def curve_band(per_seed: dict[int, list[tuple[int, float]]], confidence: float) -> tuple[np.ndarray, ...]:
    """(steps, mean, low, high) over seeds at every step some seed reported a reward
    (the seeds of one config share the step grid). A band only where two or more seeds
    have a value there."""
    by_step: dict[int, list[float]] = {}
    for pts in per_seed.values():
        for s, r in pts:
            by_step.setdefault(s, []).append(r)
    steps = np.array(sorted(by_step))
    mean, low, high = [], [], []
    for s in steps:
        est = mean_ci(by_step[s], confidence=confidence)
        mean.append(est.value)
        low.append(est.low if est.n >= 2 else math.nan)
        high.append(est.high if est.n >= 2 else math.nan)
    return steps, np.array(mean), np.array(low), np.array(high)


def schedule_marks(sweep: dict) -> list[tuple[int, str]]:
    """(step, label) of each change of the schedule every trial trained with (sweep.json;
    each lands at the first update boundary at or past its step)."""
    from ism_lab.interventions.changes import change_from_event

    out = []
    for entry in sweep.get("schedule") or []:
        change = change_from_event(entry["change"])
        if change is not None:
            out.append((int(entry["step"]), change.label()))
    return out


def fig3_training_curves(data: SweepData, path: Path) -> Path:
    plt = _plt()
    conf = data.config["report"]["confidence"]
    layouts = data.layouts
    fig, axes = plt.subplots(1, len(layouts), figsize=(5 * len(layouts), 3.8), dpi=120, squeeze=False)
    for ax, layout in zip(axes[0], layouts):
        for mode in data.modes:
            per_seed = data.curves.get((layout, mode), {})
            if not per_seed:
                continue
            steps, mean, low, high = curve_band(per_seed, conf)
            ax.plot(steps, mean, color=COLORS[mode], lw=1.6, label=f"{METHOD_NAMES[mode]} (n={len(per_seed)})")
            ax.fill_between(steps, low, high, color=COLORS[mode], alpha=0.2, lw=0)
        for base in data.config["eval"]["baselines"]:
            vals = [
                e["score_per_robot_per_episode"]
                for e in data.evals
                if e["layout"] == layout and e["method"] == base and e["n_robots"] == 4
            ]
            if vals:
                ax.axhline(float(np.mean(vals)), color=COLORS[base], ls="--", lw=1, label=f"{base} (4 robots)")
        for step, label in schedule_marks(data.sweep):
            ax.axvline(step, color="0.5", lw=0.8, ls=":")
            ax.annotate(
                label, (step, 1.0), xycoords=("data", "axes fraction"), rotation=90, va="top", ha="right", fontsize=6
            )
        ax.set_title(layout)
        ax.set_xlabel("agent steps (robot decisions)")
        ax.grid(alpha=0.3)
    axes[0][0].set_ylabel("average reward per robot-episode")
    key_on_last_drawn(axes)
    fig.suptitle(f"Training curves, mean over seeds with {conf:.0%} t band (Student's, pointwise)")
    return _save(fig, path, plt)


def fig4_score_per_robot(data: SweepData, t2: list[dict], path: Path) -> Path:
    plt = _plt()
    actions = data.config["report"]["actions"]
    robots = data.config["eval"]["robots"]
    methods = data.methods
    layouts = data.layouts
    fig, axes = plt.subplots(1, len(layouts), figsize=(5 * len(layouts), 3.8), dpi=120, squeeze=False)
    width = 0.8 / max(len(methods), 1)
    x = np.arange(len(robots))
    for ax, layout in zip(axes[0], layouts):
        paper_label: str | None = "paper (text, 4 robots)"  # on the first bar with a paper figure only
        for i, method in enumerate(methods):
            rows = {
                r["n_robots"]: r
                for r in t2
                if r["layout"] == layout and r["method"] == method and r["actions"] in (actions, "scripted")
            }
            vals = np.array([rows[n]["score_per_robot_per_episode"] if n in rows else np.nan for n in robots], float)
            lo = np.array([rows[n]["score_per_robot_per_episode_low"] if n in rows else np.nan for n in robots], float)
            hi = np.array([rows[n]["score_per_robot_per_episode_high"] if n in rows else np.nan for n in robots], float)
            err = np.nan_to_num(np.vstack([vals - lo, hi - vals]))
            xs = x - 0.4 + (i + 0.5) * width
            ax.bar(xs, vals, width, yerr=err, capsize=2, color=COLORS[method], label=METHOD_NAMES[method])
            paper = [rows[n].get("paper_score_per_robot") if n in rows else None for n in robots]
            pts = [(xv, p) for xv, p in zip(xs, paper) if p is not None]
            if pts:
                ax.plot([p[0] for p in pts], [p[1] for p in pts], "kx", ms=6, label=paper_label)
                paper_label = None
        ax.set_xticks(x, [f"{n} robots" for n in robots])
        ax.axhline(0, color="k", lw=0.5)
        ax.set_title(layout)
        ax.grid(alpha=0.3, axis="y")
    axes[0][0].set_ylabel("score per robot per episode")
    handles, labels = axes[0][0].get_legend_handles_labels()
    seen = dict(zip(labels, handles))
    for ax in axes[0][1:]:
        for h, lab in zip(*ax.get_legend_handles_labels()):
            seen.setdefault(lab, h)
    axes[0][-1].legend(seen.values(), seen.keys(), loc="best", fontsize=7)
    fig.suptitle(f"Average score per robot by team size (trained with 4; {actions} actions)")
    return _save(fig, path, plt)


def key_on_last_drawn(axes) -> None:
    """The legend, on the last panel that has labelled lines: a sweep half done (or a
    layout with nothing to show) leaves later panels empty, and a legend asked of an empty
    one is no legend, and a warning."""
    drawn = [ax for row in axes for ax in row if ax.get_legend_handles_labels()[0]]
    if drawn:
        drawn[-1].legend(loc="best", fontsize=7)


def _save(fig, path: Path, plt) -> Path:
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)
    return path
