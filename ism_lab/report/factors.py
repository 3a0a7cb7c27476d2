"""The factor table of issue 29's point 5: which factor moves the ISM's gain over Local?

Each arm is one sweep (factors_fast.yaml, factors_slow.yaml, factors_respawn.yaml: one
world each, otherwise alike). In every arm, layout and method the *gain* is the method's
mean team score (4 robots, sampled actions; the arms' declared primary endpoint) minus
Local-MARL's. A factor's *effect* on the gain is the arm's gain minus the reference arm's
(a difference of differences over four independent groups of seeds), with a Welch-type
t interval (Satterthwaite's degrees of freedom), and Holm's correction over every effect
of the table: one family, "does any factor move any method's gain in any layout?".

Beside the means, the paper's own statistic: the maximum over seeds of each method's
score and of Local's, so a reader sees what reporting the best seed does.

    python -m ism_lab.report.factors REFERENCE_DIR ARM_DIR [ARM_DIR ...]   # markdown
"""

from __future__ import annotations

import math
from typing import Sequence

import numpy as np
from scipy import stats

from ism_lab.report.stats import Estimate, finite, fmt_p, holm

MEASURE = "team_score_per_episode"


def difference_of_differences(a1, b1, a2, b2, *, confidence: float = 0.95):
    """(mean a1 - mean b1) - (mean a2 - mean b2) along the last axis (vectorised):
    (effect, low, high, p) with Satterthwaite's degrees of freedom."""
    groups = [np.asarray(g, dtype=float) for g in (a1, b1, a2, b2)]
    n = [g.shape[-1] for g in groups]
    v = [g.var(axis=-1, ddof=1) / k for g, k in zip(groups, n)]
    effect = groups[0].mean(-1) - groups[1].mean(-1) - groups[2].mean(-1) + groups[3].mean(-1)
    se2 = sum(v)
    with np.errstate(divide="ignore", invalid="ignore"):
        df = se2**2 / sum(vi**2 / (k - 1) for vi, k in zip(v, n))
        t = effect / np.sqrt(se2)
    half = stats.t.ppf(0.5 + confidence / 2, df) * np.sqrt(se2)
    return effect, effect - half, effect + half, 2 * stats.t.sf(np.abs(t), df)


def effect_ci(
    a1: Sequence[float], b1: Sequence[float], a2: Sequence[float], b2: Sequence[float], *, confidence: float = 0.95
) -> Estimate:
    groups = [finite(g) for g in (a1, b1, a2, b2)]
    if min(len(g) for g in groups) < 2:
        return Estimate(math.nan, math.nan, math.nan, min(len(g) for g in groups))
    e, lo, hi, p = difference_of_differences(*groups, confidence=confidence)
    return Estimate(float(e), float(lo), float(hi), min(len(g) for g in groups), float(p))


def _scores(evals: list[dict], layout: str, method: str) -> list[float]:
    return [
        e[MEASURE]
        for e in evals
        if e["layout"] == layout
        and e["method"] == method
        and e["source"] == "trained"
        and e["n_robots"] == 4
        and e["actions"] == "sampled"
    ]


def factor_rows(
    reference: tuple[str, list[dict]], arms: list[tuple[str, list[dict]]], *, confidence: float = 0.95
) -> list[dict]:
    """One row per (arm, layout, method): the gain over Local in the arm and in the
    reference, the effect with its interval, Holm over all rows, and the maximum over
    seeds. `reference`, `arms`: (name, evaluation rows) of each sweep."""
    ref_name, ref = reference
    rows = []
    for name, evals in arms:
        layouts = list(dict.fromkeys(e["layout"] for e in evals))
        methods = [m for m in dict.fromkeys(e["method"] for e in evals if e["source"] == "trained") if m != "local"]
        for layout in layouts:
            for method in methods:
                a1, b1 = _scores(evals, layout, method), _scores(evals, layout, "local")
                a2, b2 = _scores(ref, layout, method), _scores(ref, layout, "local")
                est = effect_ci(a1, b1, a2, b2, confidence=confidence)
                rows.append(
                    {
                        "arm": name,
                        "reference": ref_name,
                        "layout": layout,
                        "method": method,
                        "gain": float(np.mean(a1) - np.mean(b1)) if a1 and b1 else math.nan,
                        "reference_gain": float(np.mean(a2) - np.mean(b2)) if a2 and b2 else math.nan,
                        **est.as_dict("effect"),
                        "max_method": max(a1, default=math.nan),
                        "max_local": max(b1, default=math.nan),
                        "reference_max_method": max(a2, default=math.nan),
                        "reference_max_local": max(b2, default=math.nan),
                    }
                )
    for r, adjusted in zip(rows, holm([r.get("effect_p", math.nan) for r in rows])):
        r["effect_p_holm"] = adjusted
        r["verdict"] = (
            "no test"
            if not math.isfinite(adjusted)
            else "not resolved"
            if adjusted >= 1 - confidence
            else "raises the gain"
            if r["effect"] > 0
            else "lowers the gain"
        )
    return rows


def markdown(rows: list[dict]) -> str:
    lines = [
        f"Gain: method minus Local-MARL, team score per episode (4 robots, sampled actions); effect: the arm's "
        f"gain minus the reference's, Welch-type interval, Holm over all {len(rows)} effects. Max: the "
        "paper's statistic, the best seed's score (method / Local).",
        "",
        "| arm | layout | method | gain | reference gain | effect [95% CI] | p | Holm p | verdict "
        "| max over seeds (arm) | max over seeds (reference) |",
        "|" + " --- |" * 11,
    ]
    for r in rows:
        lines.append(
            f"| {r['arm']} | {r['layout']} | {r['method']} | {r['gain']:+.1f} | {r['reference_gain']:+.1f} "
            f"| {r['effect']:+.1f} [{r['effect_low']:.1f}, {r['effect_high']:.1f}] | {fmt_p(r.get('effect_p'))} "
            f"| {fmt_p(r['effect_p_holm'])} | {r['verdict']} | {r['max_method']:.1f} / {r['max_local']:.1f} "
            f"| {r['reference_max_method']:.1f} / {r['reference_max_local']:.1f} |"
        )
    return "\n".join(lines) + "\n"


if __name__ == "__main__":
    import sys
    from pathlib import Path

    from ism_lab.report.from_tables import can_rerender, read_table
    from ism_lab.report.data import load

    def evals(folder: str) -> tuple[str, list[dict]]:
        f = Path(folder)
        rows = read_table(f / "tables" / "evaluations.csv") if can_rerender(f) else load(f).evals
        return f.name, rows

    print(markdown(factor_rows(evals(sys.argv[1]), [evals(a) for a in sys.argv[2:]])))
