"""The report's lead: the sweep's declared primary endpoint (`ism_lab/sweep/endpoint.py`),
each of its comparisons with Welch's t interval (a paired t interval for a condition
against the policies' own setting), and Holm's correction over the declared family.

A comparison is *resolved* when its Holm-adjusted p is below 1 - the report's
confidence. Its corrected interval is drawn at Holm's level for its step (see
`stats.holm_confidence`), so it excludes zero when that step rejects. Everything else
in the report is secondary: uncorrected, and labelled so.
"""

from __future__ import annotations

import math

from ism_lab.report.cells import ci
from ism_lab.report.data import METHOD_NAMES, SweepData
from ism_lab.report.stats import difference_ci, fmt_p, holm, holm_confidence, mean_ci
from ism_lab.sweep.endpoint import MEASURE_WORDS, PrimaryEndpoint

SCORE = "score_per_robot_per_episode"


def endpoint(data: SweepData) -> PrimaryEndpoint | None:
    raw = data.config.get("primary")
    return PrimaryEndpoint.model_validate(raw) if raw else None


def _mode_values(data: SweepData, ep: PrimaryEndpoint, layout: str, mode: str) -> list[float]:
    if ep.measure == "final_reward":
        return [r["final_avg_reward"] for r in data.runs if r["layout"] == layout and r["method"] == mode]
    return [
        e["team_score_per_episode"]
        for e in data.evals
        if e["layout"] == layout
        and e["method"] == mode
        and e["source"] == "trained"
        and e["n_robots"] == ep.robots
        and e["actions"] == ep.actions
    ]


def _comparisons(data: SweepData, ep: PrimaryEndpoint) -> list[dict]:
    """One row per comparison of the family, with what its intervals are computed from
    (`_recompute`: the same at another confidence)."""
    rows = []
    if ep.measure == "condition_change":
        names = list(dict.fromkeys(c["condition"] for c in data.conditions))
        for layout in data.layouts:
            for mode in data.modes:
                own = {
                    e["seed"]: e[SCORE]
                    for e in data.evals
                    if e["layout"] == layout
                    and e["method"] == mode
                    and e["source"] == "trained"
                    and e["n_robots"] == ep.robots
                    and e["actions"] == ep.actions
                }
                for name in names:
                    got = {
                        c["seed"]: c[SCORE]
                        for c in data.conditions
                        if c["layout"] == layout
                        and c["method"] == mode
                        and c["condition"] == name
                        and c["n_robots"] == ep.robots
                    }
                    seeds = sorted(set(got) & set(own))
                    if not seeds:
                        continue
                    changes = [got[s] - own[s] for s in seeds]
                    rows.append(
                        {
                            "layout": layout,
                            "method": mode,
                            "condition": name,
                            "n": len(seeds),
                            "_recompute": (lambda c, ch=changes: mean_ci(ch, confidence=c, test=True)),
                        }
                    )
        return rows
    versus = ep.versus
    assert versus is not None  # PrimaryEndpoint's validator: a comparison of modes declares its versus
    for layout in data.layouts:
        ref = _mode_values(data, ep, layout, versus)
        for mode in data.modes:
            if mode == ep.versus:
                continue
            mine = _mode_values(data, ep, layout, mode)
            rows.append(
                {
                    "layout": layout,
                    "method": mode,
                    "condition": None,
                    "n": min(len(mine), len(ref)),
                    "seeds": f"{len(mine)} / {len(ref)}",
                    "reference_mean": (sum(ref) / len(ref)) if ref else None,
                    "_recompute": (lambda c, a=mine, b=ref: difference_ci(a, b, confidence=c)),
                    "_relative": (lambda c, a=mine, b=ref: difference_ci(a, b, relative=True, confidence=c)),
                }
            )
    return rows


def primary_rows(data: SweepData) -> list[dict]:
    """The primary endpoint's comparisons with their corrected verdicts (empty when the
    sweep declared none)."""
    ep = endpoint(data)
    if ep is None or (ep.versus and ep.versus not in data.modes):
        return []
    if ep.measure == "converged_budget":
        from ism_lab.report.convergence import budget_rows

        assert ep.tail is not None and ep.gain is not None  # the validator: converged_budget declares its rule
        return budget_rows(
            data.curves,
            data.layouts,
            data.modes,
            tail=ep.tail,
            gain=ep.gain,
            windows=data.config["report"]["final_windows"],
        )
    conf = data.config["report"]["confidence"]
    alpha = 1.0 - conf
    rows = _comparisons(data, ep)
    for r in rows:
        r.update(r["_recompute"](conf).as_dict("difference"))
        if "_relative" in r:
            r.update(r["_relative"](conf).as_dict("inc_pct"))
    families: dict[str, list[int]] = {}
    for i, r in enumerate(rows):
        families.setdefault(r["layout"] if ep.family == "layout" else "sweep", []).append(i)
    for members in families.values():
        ps = [rows[i].get("difference_p", math.nan) for i in members]
        for i, adjusted, level in zip(members, holm(ps), holm_confidence(ps, conf)):
            r = rows[i]
            r["family"] = f"{r['layout']}" if ep.family == "layout" else "the sweep"
            r["family_size"] = int(sum(math.isfinite(p) for p in ps))
            r["p_holm"] = adjusted
            r["corrected_confidence"] = level
            if math.isfinite(level):
                r.update(r["_recompute"](level).as_dict("corrected"))
            r["verdict"] = (
                "no test"
                if not math.isfinite(adjusted)
                else "not resolved"
                if adjusted >= alpha
                else "higher"
                if r["difference"] > 0
                else "lower"
            )
    for r in rows:
        for key in ("_recompute", "_relative", "inc_pct_p", "corrected_p"):  # the p is the difference's
            r.pop(key, None)
    return rows


def _ci(r: dict, key: str, nd: int = 1) -> str:
    return ci(r, key, nd)


def _endpoint_words(ep: PrimaryEndpoint) -> str:
    """The endpoint's line with the reference mode's name in place of its key."""
    if ep.versus is None:
        return ep.words()
    return ep.words().replace(f"minus {ep.versus}", f"minus {METHOD_NAMES.get(ep.versus)}")


def markdown(data: SweepData, rows: list[dict]) -> list[str]:
    ep = endpoint(data)
    lines = ["## Primary endpoint", ""]
    if ep is None:
        return lines + [
            "This sweep declared no primary endpoint (it ran before sweeps declared one): every "
            "comparison in this report is secondary.",
            "",
        ]
    conf = data.config["report"]["confidence"]
    lines += [
        f"**Question**: {ep.question}",
        "",
        f"- **Endpoint**: {_endpoint_words(ep)}.",
        f"- **Family**: {'all comparisons of the sweep' if ep.family == 'sweep' else 'the comparisons within each layout'}"
        f" ({len(rows)} in all), Holm-corrected at {1 - conf:.0%}.",
        "- **Declared**: "
        + (
            "after the trials ran (issue 29): the measure the docs already quoted, so a "
            "post-hoc choice; a fresh sweep declares it before it starts."
            if ep.declared_after_runs
            else "in the sweep file, before the runs."
        ),
    ]
    departures = data.sweep.get("primary_departures") or []
    if ep.versus and ep.versus not in data.modes:
        departures = [*departures, f"the reference mode {ep.versus!r} was not run"]
    if departures:
        lines.append("- **This run departs from the declaration**: " + "; ".join(departures) + ".")
    lines.append("")
    if ep.measure == "converged_budget":
        return lines + _budget_md(rows)
    if not rows:
        return lines + ["(nothing to compare in this run)", ""]
    resolved = [r for r in rows if r["verdict"] in ("higher", "lower")]
    lines += [
        f"**{len(resolved)} of {len(rows)} comparisons resolved after Holm's correction**"
        + (
            ": "
            + "; ".join(
                f"{r['layout']} {METHOD_NAMES[r['method']]}"
                + (f" {r['condition']}" if r["condition"] else "")
                + f" {r['verdict']}"
                for r in resolved
            )
            if resolved
            else ""
        )
        + ".",
        "",
    ]
    cond = ep.measure == "condition_change"
    # the validator: condition_change has no versus, every other measure here has one
    unit = "change vs own setting" if cond or ep.versus is None else f"minus {METHOD_NAMES[ep.versus]}"
    head = (
        ["layout", "method"]
        + (["condition"] if cond else [])
        + ["seeds", f"{unit} [{conf:.0%} CI]"]
        + ([] if cond or ep.measure == "final_reward" else ["in % of the reference [CI]"])
        + ["p", "Holm p", "corrected interval", "verdict"]
    )
    lines += ["| " + " | ".join(head) + " |", "|" + " --- |" * len(head)]
    for r in rows:
        cells = [r["layout"], METHOD_NAMES[r["method"]]] + ([r["condition"]] if cond else [])
        cells += [str(r.get("seeds", r["n"])), _ci(r, "difference")]
        if not (cond or ep.measure == "final_reward"):
            cells.append(_ci(r, "inc_pct"))
        level = r.get("corrected_confidence", math.nan)
        cells += [
            fmt_p(r.get("difference_p")),
            fmt_p(r.get("p_holm")),
            (f"{_ci(r, 'corrected')} at {level:.2%}" if math.isfinite(level) else "—"),
            r["verdict"],
        ]
        lines.append("| " + " | ".join(cells) + " |")
    how = (
        "a paired t interval over seeds (the same policies under both settings)"
        if cond
        else "Welch's t interval (the two modes' seeds are separate runs); the % is the same interval in % of the "
        "reference's mean"
    )
    lines += [
        "",
        f"Intervals: {how}. *Corrected interval*: at Holm's level for the comparison's step, so it "
        "excludes zero when that step rejects (Holm stops at the first step that does not). Measure: "
        + MEASURE_WORDS[ep.measure]
        + ".",
        "",
    ]
    return lines


def _budget_md(rows: list[dict]) -> list[str]:
    """A pilot's lead: the budget per layout and mode (no comparisons, nothing to correct)."""
    if not rows:
        return ["(no training curves in this run)", ""]
    lines = [
        "| layout | method | seeds | converged at | layout's budget | reward at 2.5 M | reward at the end |",
        "| --- | --- | --- | --- | --- | --- | --- |",
    ]
    for r in rows:

        def steps(v, r=r):
            return f"{v / 1e6:g} M" if v else f"not by {r['last_step'] / 1e6:g} M"

        lines.append(
            f"| {r['layout']} | {METHOD_NAMES[r['method']]} | {r['seeds']} | {steps(r['budget'])} | "
            f"{steps(r['layout_budget'])} | {r['reward_at_2_5m']:.1f} | {r['reward_at_end']:.1f} |"
        )
    return lines + [
        "",
        "The mean curve over seeds; *converged at*: the first budget from which the rule holds to "
        "the end (ism_lab/report/convergence.py); a layout's budget is the largest over its modes.",
        "",
    ]
