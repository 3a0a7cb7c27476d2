"""The report's part for evaluation conditions (`ism_lab/sweep/conditions.py`): how the trained
policies fare when they run under other settings than they were trained with.

* `condition_table`: one row per (layout trained on, mode, condition, team): the score per
  robot and episode (the training curve's unit), mean over seeds with a t
  interval, and its change against the same policies under their own training settings.
* `transfer_table`: when the grid varies `layout`: trained on (rows, one per team where
  the conditions ran several) x evaluated on (columns), per mode.
* `fig_network`: when the grid varies `comm.drop`: score against the drop rate, one
  line per method with a radio (ISM-Shared, CommNet) and other setting (e.g. delay), a
  band for the interval, with the sweep's methods without a radio (Local-MARL,
  ISM-Global, MAPPO) of the same layout as reference bands.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ism_lab.methods import METHODS
from ism_lab.report.data import METHOD_NAMES, SweepData
from ism_lab.report.stats import mean_ci

SCORE = "score_per_robot_per_episode"


def _conf(data: SweepData) -> dict:
    return {"confidence": data.config["report"]["confidence"]}


def own_setting_scores(data: SweepData, layout: str, mode: str, robots: int) -> dict[int, float]:
    """Seed -> score of the trials under their own training settings (the ordinary
    evaluation, the report's actions), with the team size the conditions use."""
    actions = data.config["report"]["actions"]
    return {
        e["seed"]: e[SCORE]
        for e in data.evals
        if e["layout"] == layout
        and e["method"] == mode
        and e["source"] == "trained"
        and e["n_robots"] == robots
        and e["actions"] == actions
    }


def condition_key(c: dict) -> tuple[str, str, str, int]:
    """What tells one condition's per-seed rows from another's: the layout trained on, the
    mode, the condition and the team (a sweep may run one grid with several teams, as the
    interventions study's 3, 4 and 5 robots, each its own evaluation)."""
    return (c["layout"], c["method"], c["condition"], int(c["n_robots"]))


def condition_table(data: SweepData) -> list[dict]:
    rows = []
    groups: dict[tuple, list[dict]] = {}
    for c in data.conditions:
        groups.setdefault(condition_key(c), []).append(c)
    conditions = list(dict.fromkeys((name, robots) for _, _, name, robots in groups))
    for layout in data.layouts:
        for mode in data.modes:
            for name, robots in conditions:
                got = groups.get((layout, mode, name, robots))
                if not got:
                    continue
                base = own_setting_scores(data, layout, mode, robots)
                by_seed = {c["seed"]: c[SCORE] for c in got}
                est = mean_ci(list(by_seed.values()), **_conf(data))
                seeds = sorted(set(by_seed) & set(base))  # the same policies: paired by seed
                change = mean_ci([by_seed[s] - base[s] for s in seeds], test=True, **_conf(data)) if seeds else None
                rows.append(
                    {
                        "layout": layout,
                        "method": mode,
                        "condition": name,
                        "set": got[0]["set"],
                        "robots": robots,
                        "seeds": len(by_seed),
                        **est.as_dict("score"),
                        **(change.as_dict("vs_own") if change else {}),
                        "paths": sorted({c["path"] for c in got}),
                    }
                )
    return rows


def transfer_table(data: SweepData, rows: list[dict]) -> list[dict]:
    """Rows of condition_table whose condition sets `layout`, as trained x evaluated on."""
    out = []
    for r in rows:
        if "layout" in r["set"]:
            out.append(
                {
                    "trained_on": r["layout"],
                    "evaluated_on": Path(str(r["set"]["layout"])).stem,
                    "method": r["method"],
                    "robots": r["robots"],
                    **{k: v for k, v in r.items() if k.startswith(("score", "vs_own"))},
                }
            )
    return out


def fmt(r: dict, key: str) -> str:
    v = r.get(key)
    if v is None or not np.isfinite(v):
        return "—"
    lo, hi = r.get(f"{key}_low"), r.get(f"{key}_high")
    band = f" [{lo:.1f}, {hi:.1f}]" if lo is not None and hi is not None and np.isfinite(lo) and np.isfinite(hi) else ""
    return f"{v:.1f}{band}"


def markdown(data: SweepData, rows: list[dict], figure: str | None) -> list[str]:
    if not rows:
        return []
    lines = ["## Evaluation conditions", ""]
    for section in data.config["conditions"]:
        grid = ", ".join(f"`{k}` in {v}" for k, v in section["grid"].items())
        modes = ", ".join(METHOD_NAMES[m] for m in (section.get("modes") or data.modes))
        lines.append(
            f"- every trained policy of {modes} under each combination of {grid}, with {section['robots']} robots"
        )
    lines += [
        "",
        f"Each condition: {data.config['eval']['steps']:,} team decision steps on the evaluation worlds, "
        f"{data.config['report']['actions']} actions. Score per robot and episode, mean over seeds "
        "[95% t interval]; *vs own*: the change against the same policies under their own training "
        "settings (paired by seed, paired t interval).",
        "",
    ]
    transfer = transfer_table(data, rows)
    if transfer:
        lines += _transfer_md(transfer)
    if figure:
        lines += [f"![score against drop rate]({figure})", ""]
    lines += [
        "| layout | method | condition | robots | seeds | score [95% CI] | vs own [95% CI] |",
        "| --- | --- | --- | --- | --- | --- | --- |",
    ]
    for r in rows:
        lines.append(
            f"| {r['layout']} | {METHOD_NAMES[r['method']]} | {r['condition']} | {r['robots']} | {r['seeds']} | "
            f"{fmt(r, 'score')} | {fmt(r, 'vs_own')} |"
        )
    return lines + [""]


def _transfer_md(transfer: list[dict]) -> list[str]:
    """One table per method: rows trained on (and the team, where the conditions ran
    several), columns evaluated on."""
    lines = []
    evaluated = list(dict.fromkeys(t["evaluated_on"] for t in transfer))
    for method in dict.fromkeys(t["method"] for t in transfer):
        mine = [t for t in transfer if t["method"] == method]
        rows = list(dict.fromkeys((t["trained_on"], t["robots"]) for t in mine))
        several = len({robots for _, robots in rows}) > 1
        lines += [
            f"**Layout transfer, {METHOD_NAMES[method]}** (rows: trained on"
            + (", the team evaluated" if several else "")
            + "; columns: evaluated on):",
            "",
            "| trained on | " + " | ".join(evaluated) + " |",
            "| --- |" + " --- |" * len(evaluated),
        ]
        for trained, robots in rows:
            cells = []
            for ev in evaluated:
                hit = [t for t in mine if (t["trained_on"], t["robots"], t["evaluated_on"]) == (trained, robots, ev)]
                cells.append(fmt(hit[0], "score") if hit else "—")
            label = f"{trained}, {robots} robots" if several else trained
            lines.append(f"| {label} | " + " | ".join(cells) + " |")
        lines.append("")
    return lines


def fig_network(data: SweepData, rows: list[dict], path: Path) -> Path | None:
    """Score against comm.drop (see module docstring); None when the grid has no drop."""
    section = next((g for g in data.config.get("conditions") or [] if "comm.drop" in g["grid"]), None)
    if section is None:
        return None
    from ism_lab.report.figures import COLORS, _plt, _save, key_on_last_drawn

    plt = _plt()
    grid, robots = section["grid"], section["robots"]
    rows = [r for r in rows if set(r["set"]) == set(grid)]
    others = [k for k in grid if k != "comm.drop"]
    layouts = [lay for lay in data.layouts if any(r["layout"] == lay for r in rows)]
    fig, axes = plt.subplots(1, len(layouts), figsize=(5 * len(layouts), 3.8), dpi=120, squeeze=False)
    drops = sorted(grid["comm.drop"])
    radio = [m for m in data.modes if METHODS[m].radio and any(r["method"] == m for r in rows)]
    # one colour map and marker per method with a radio, so ISM-Shared and CommNet read apart
    styles = {"shared": (plt.cm.viridis, "o-"), "commnet": (plt.cm.plasma, "s--")}
    for ax, layout in zip(axes[0], layouts):
        for mode in (m for m in data.modes if not METHODS[m].radio):
            base = list(own_setting_scores(data, layout, mode, robots).values())
            if base:
                est = mean_ci(base, **_conf(data))
                ax.axhspan(est.low, est.high, color=COLORS[mode], alpha=0.15, lw=0)
                ax.axhline(est.value, color=COLORS[mode], lw=1.2, ls="--", label=f"{METHOD_NAMES[mode]} (own setting)")
        for mode in radio:
            cmap, marker = styles.get(mode, (plt.cm.cividis, "^-"))
            series: dict[tuple, list[dict]] = {}
            for r in rows:
                if r["layout"] == layout and r["method"] == mode:
                    series.setdefault(tuple((k, r["set"].get(k)) for k in others), []).append(r)
            for i, (key, pts) in enumerate(series.items()):
                pts = sorted(pts, key=lambda r: r["set"]["comm.drop"])
                x = [r["set"]["comm.drop"] for r in pts]
                label = ", ".join(f"{k.split('.')[-1]} {v}" for k, v in key) or METHOD_NAMES[mode]
                color = cmap(i / max(len(series) - 1, 1)) if len(series) > 1 else COLORS[mode]
                ax.plot(
                    x,
                    [r["score"] for r in pts],
                    marker,
                    color=color,
                    lw=1.5,
                    ms=3,
                    label=f"{METHOD_NAMES[mode]}, {label}",
                )
                ax.fill_between(
                    x, [r["score_low"] for r in pts], [r["score_high"] for r in pts], color=color, alpha=0.2, lw=0
                )
        ax.set_xticks(drops)
        ax.set_title(layout)
        ax.set_xlabel("upload drop rate (comm.drop)")
        ax.grid(alpha=0.3)
    axes[0][0].set_ylabel(f"score per robot-episode ({robots} robots)")
    key_on_last_drawn(axes)
    conf = data.config["report"]["confidence"]
    who = " and ".join(METHOD_NAMES[m] for m in radio) or "ISM-Shared"
    # two lines: on one layout's panel the one-line title ran past the figure's edges
    fig.suptitle(f"{who} over a lossy network\nmean over seeds, {conf:.0%} t band", fontsize=10)
    return _save(fig, path, plt)
