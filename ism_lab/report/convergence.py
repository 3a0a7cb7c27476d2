"""When does a training curve stop rising? A pilot's primary endpoint
(`measure: converged_budget`, ism_lab/sweep/endpoint.py) declares a stopping rule: the
last `tail` of training gains under `gain` of the reward. For a budget B on the curve's
step grid:

    r(x)   = the mean reward of the last `windows` summary windows at or before step x
    gain(B) = r(B) - r((1 - tail) * B)
    B meets the rule when gain(B) < gain * |r(B)|

The converged budget is the first B from which every later budget meets the rule too
(so a curve that flattens and then climbs again has not converged), or None when the
curve still rises at its end. It is read on the mean curve over seeds: single seeds
jump by more than the rule's 2 %.
"""

from __future__ import annotations

import numpy as np


def _smoothed(steps: np.ndarray, reward: np.ndarray, x: float, windows: int) -> float:
    upto = reward[steps <= x]
    return float(upto[-windows:].mean()) if len(upto) else float("nan")


def converged_budget(points: list[tuple[int, float]], *, tail: float, gain: float, windows: int = 3) -> int | None:
    """The first budget from which the rule holds to the end (see module docstring)."""
    if not points:
        return None
    steps = np.array([p[0] for p in points], dtype=float)
    reward = np.array([p[1] for p in points], dtype=float)
    meets = []
    for b in steps:
        now, before = _smoothed(steps, reward, b, windows), _smoothed(steps, reward, (1 - tail) * b, windows)
        meets.append(bool(np.isfinite(before) and now - before < gain * abs(now)))
    if not meets[-1]:
        return None
    first = len(meets) - 1
    while first > 0 and meets[first - 1]:
        first -= 1
    return int(steps[first])


def mean_curve(per_seed: dict[int, list[tuple[int, float]]]) -> list[tuple[int, float]]:
    """The mean over seeds at every step all seeds reported (the seeds of one config
    share the step grid)."""
    by_step: dict[int, list[float]] = {}
    for pts in per_seed.values():
        for s, r in pts:
            by_step.setdefault(s, []).append(r)
    return [(s, float(np.mean(v))) for s, v in sorted(by_step.items()) if len(v) == len(per_seed)]


def budget_rows(
    curves: dict, layouts: list[str], modes: list[str], *, tail: float, gain: float, windows: int, at: int = 2_500_000
) -> list[dict]:
    """Per layout and mode: the converged budget of the mean curve, the reward at the
    paper's 2.5 M steps and at the end; per layout, the largest budget over its modes
    (None when any mode has not converged)."""
    rows = []
    for layout in layouts:
        mine = []
        for mode in modes:
            curve = mean_curve(curves.get((layout, mode), {}))
            if not curve:
                continue
            steps = np.array([p[0] for p in curve], dtype=float)
            reward = np.array([p[1] for p in curve], dtype=float)
            budget = converged_budget(curve, tail=tail, gain=gain, windows=windows)
            mine.append(budget)
            rows.append(
                {
                    "layout": layout,
                    "method": mode,
                    "seeds": len(curves[(layout, mode)]),
                    "budget": budget,
                    "last_step": int(steps[-1]),
                    "reward_at_2_5m": _smoothed(steps, reward, at, windows),
                    "reward_at_end": _smoothed(steps, reward, steps[-1], windows),
                }
            )
        known = [b for b in mine if b is not None]
        budgets = None if not mine or len(known) < len(mine) else max(known)  # None: some mode never converged
        for r in rows:
            if r["layout"] == layout:
                r["layout_budget"] = budgets or None
    return rows
