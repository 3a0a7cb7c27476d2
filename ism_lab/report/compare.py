"""Two sweeps' policies under the same evaluation conditions, side by side: does training
one way (say over a lossy network, `comm_trained_drop.yaml`) make a policy fare better
under a condition than training another way (a perfect network, `comm_network.yaml`)?

    ism-lab compare BASE OTHER        # writes OTHER/compare_<BASE's folder name>/

Each sweep's per-seed condition scores (`SweepData.conditions`, what its own report's
condition table summarises) are paired on layout trained on, mode, condition and team
size, and the difference OTHER - BASE gets Welch's t interval and p over the two sweeps'
seeds (separate training runs: a seed number does not pair them); a verdict needs
Holm's correction across all the rows of the comparison (one family: "does training
this way change the score under any condition?"). Rows where both
sweeps hold the very same policies (a mode `--reuse` copied from one sweep into both)
are left out: a difference there says nothing.

    DIR/COMPARE.md      what was compared, the paired table, the figure
    DIR/compare.csv     the same rows, with the run folders they came from
    DIR/compare.png     when the conditions vary comm.drop: score against the drop rate,
                        one panel per layout and other setting (e.g. delay), both sweeps
"""

from __future__ import annotations

import hashlib
import json
import math
import os
from pathlib import Path

from ism_lab.report import conditions
from ism_lab.report.data import METHOD_NAMES, SweepData, load
from ism_lab.report.stats import difference_ci, fmt_p, holm, mean_ci
from ism_lab.files import atomic_write_text
from ism_lab.rl.runs import RunDir

SCORE = conditions.SCORE


def _resolved(data: SweepData, key: str):
    """A dotted key's value in the sweep's resolved experiment (sweep.json), e.g. comm.drop."""
    value = data.sweep.get("experiment") or {}
    for part in key.split("."):
        value = value.get(part) if isinstance(value, dict) else None
    return value


def _yaml_value(v) -> str:
    """As a sweep file writes it: true, null, 0.5 (the condition names' spelling)."""
    return json.dumps(v) if isinstance(v, bool) or v is None else str(v)


def label(data: SweepData, other: SweepData) -> str:
    """A sweep's name and its values of the training overrides in which the two differ
    (read from the resolved experiments, so a default on one side shows its value)."""
    keys = dict.fromkeys([*(data.config.get("overrides") or {}), *(other.config.get("overrides") or {})])
    values = [f"{k}={_yaml_value(_resolved(data, k))}" for k in keys if _resolved(data, k) != _resolved(other, k)]
    return data.config["name"] + (f" ({', '.join(values)})" if values else "")


def _policies(data: SweepData, layout: str, mode: str) -> set[str]:
    """The trained policies of a (layout, mode), by the hash of their weights: a trial
    `--reuse` copied into both sweeps is the same policy in both."""
    files = [
        RunDir(Path(r["path"]).name, data.out / Path(r["path"]).parent).policy_path
        for r in data.runs
        if r["layout"] == layout and r["method"] == mode
    ]
    # a sweep rebuilt from its tables has no policy files: nothing is known to be shared
    return {hashlib.sha256(f.read_bytes()).hexdigest() for f in files if f.is_file()}


def paired_rows(base: SweepData, other: SweepData) -> list[dict]:
    """One row per (layout, mode, condition, team size) both sweeps evaluated, with
    different policies."""
    conf = {"confidence": other.config["report"]["confidence"]}
    sides: dict[tuple, dict[str, dict[int, dict]]] = {}
    for which, data in (("base", base), ("other", other)):
        for c in data.conditions:
            sides.setdefault(conditions.condition_key(c), {}).setdefault(which, {})[c["seed"]] = c
    shared = {
        (layout, mode): bool(_policies(base, layout, mode) & _policies(other, layout, mode))
        for layout, mode, _, _ in sides
    }
    rows = []
    for (layout, mode, condition, _), got in sides.items():
        if len(got) < 2 or shared[layout, mode]:
            continue
        a = [got["base"][seed][SCORE] for seed in sorted(got["base"])]
        b = [got["other"][seed][SCORE] for seed in sorted(got["other"])]
        first = next(iter(got["other"].values()))
        rows.append(
            {
                "layout": layout,
                "method": mode,
                "condition": condition,
                "set": first["set"],
                "robots": first["n_robots"],
                "seeds_base": len(a),
                "seeds_other": len(b),
                **mean_ci(a, **conf).as_dict("base"),
                **mean_ci(b, **conf).as_dict("other"),
                **difference_ci(b, a, **conf).as_dict("difference"),
                "scores_base": a,  # per seed, in the order of the seeds (a study recomputes from them)
                "scores_other": b,
                "seed_numbers_base": sorted(got["base"]),
                "seed_numbers_other": sorted(got["other"]),
                "paths_base": sorted({c["path"] for c in got["base"].values()}),
                "paths_other": sorted({c["path"] for c in got["other"].values()}),
            }
        )
    for r, adjusted in zip(rows, holm([r.get("difference_p", math.nan) for r in rows])):
        r["difference_p_holm"] = adjusted
    order = {lay: i for i, lay in enumerate(dict.fromkeys(base.layouts + other.layouts))}
    return sorted(rows, key=lambda r: order.get(r["layout"], len(order)))


def _verdict(r: dict, alpha: float = 0.05) -> str:
    """From Holm's adjusted p across all rows: the family is the whole comparison."""
    p = r.get("difference_p_holm")
    if p is None or not math.isfinite(p):
        return "—"
    return "not resolved" if p >= alpha else "higher" if r["difference"] > 0 else "lower"


def markdown(base: SweepData, other: SweepData, rows: list[dict], figure: str | None, out: Path) -> str:
    a, b = label(base, other), label(other, base)
    base_at, other_at = (Path(os.path.relpath(d.out.resolve(), out.resolve())).as_posix() for d in (base, other))
    higher = sum(_verdict(r) == "higher" for r in rows)
    lower = sum(_verdict(r) == "lower" for r in rows)
    lines = [
        f"# `{other.config['name']}` against `{base.config['name']}`",
        "",
        "Generated by `ism-lab compare` from the two sweeps' run folders (a committed sweep's from its tables); every number is in "
        "`compare.csv`, each row with the run folders it came from (relative to each sweep's folder).",
        "",
        f"- Base: `{base_at}` (relative to this folder): {a}",
        f"- Other: `{other_at}`: {b}",
        "",
        "The rows are the evaluation conditions both sweeps ran on policies of their own (a mode whose "
        "policies are the same in both, copied with `--reuse`, is left out). Score per robot and episode, "
        f"mean over seeds [{other.config['report']['confidence']:.0%} t interval]; *difference*: "
        "other minus base with Welch's t interval (the two sweeps' seeds are separate runs) and its p; "
        f'*Holm p*: corrected across all {len(rows)} rows, one family ("does training this way change the '
        'score under any condition?"); *higher* / *lower* only when the Holm p is below 0.05. A '
        "comparison of two sweeps is a secondary analysis unless a sweep's config declares it primary.",
        "",
        f"**Other minus base**: higher in {higher}, lower in {lower}, not resolved in "
        f"{len(rows) - higher - lower} of {len(rows)} conditions.",
        "",
    ]
    if figure:
        lines += [f"![both sweeps against the drop rate]({figure})", ""]
    lines += [
        "| layout | method | condition | robots | seeds | base [95% CI] | other [95% CI] | difference [95% CI] "
        "| p | Holm p | verdict |",
        "| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |",
    ]
    for r in rows:
        lines.append(
            f"| {r['layout']} | {METHOD_NAMES[r['method']]} | {r['condition']} | {r['robots']} | "
            f"{r['seeds_base']} / {r['seeds_other']} | {conditions.fmt(r, 'base')} | "
            f"{conditions.fmt(r, 'other')} | {conditions.fmt(r, 'difference')} | "
            f"{fmt_p(r.get('difference_p'))} | {fmt_p(r.get('difference_p_holm'))} | {_verdict(r)} |"
        )
    if not rows:
        lines.append("| (no condition that both sweeps evaluated with policies of their own) |" + " |" * 10)
    return "\n".join(lines) + "\n"


def fig_compare(base: SweepData, other: SweepData, rows: list[dict], path: Path) -> Path | None:
    """Score against comm.drop for both sweeps, one panel per layout (columns) and per
    value of the grid's other keys (rows, e.g. delay); None without a drop grid."""
    rows = [r for r in rows if "comm.drop" in r["set"]]
    if not rows:
        return None
    from ism_lab.report.figures import _plt, _save, key_on_last_drawn

    plt = _plt()
    others = sorted({k for r in rows for k in r["set"] if k != "comm.drop"})
    panels = list(dict.fromkeys(tuple((k, r["set"].get(k)) for k in others) for r in rows))
    layouts = list(dict.fromkeys(r["layout"] for r in rows))
    fig, axes = plt.subplots(
        len(panels), len(layouts), figsize=(4.5 * len(layouts), 3.2 * len(panels)), dpi=110, squeeze=False
    )
    for i, panel in enumerate(panels):
        for j, layout in enumerate(layouts):
            ax = axes[i][j]
            pts = sorted(
                (r for r in rows if r["layout"] == layout and tuple((k, r["set"].get(k)) for k in others) == panel),
                key=lambda r: (r["method"], r["set"]["comm.drop"]),
            )
            for side, color, name in (("base", "C0", label(base, other)), ("other", "C3", label(other, base))):
                for mode in dict.fromkeys(r["method"] for r in pts):
                    line = [r for r in pts if r["method"] == mode]
                    x = [r["set"]["comm.drop"] for r in line]
                    ax.plot(
                        x,
                        [r[side] for r in line],
                        "o-",
                        color=color,
                        lw=1.5,
                        ms=3,
                        label=f"{METHOD_NAMES[mode]}, {name}",
                    )
                    ax.fill_between(
                        x,
                        [r[f"{side}_low"] for r in line],
                        [r[f"{side}_high"] for r in line],
                        color=color,
                        alpha=0.2,
                        lw=0,
                    )
            setting = ", ".join(f"{k.split('.')[-1]} {v}" for k, v in panel)
            ax.set_title(f"{layout}" + (f", {setting}" if setting else ""), fontsize=9)
            ax.grid(alpha=0.3)
            if i == len(panels) - 1:
                ax.set_xlabel("upload drop rate (comm.drop)")
            if j == 0:
                ax.set_ylabel("score per robot-episode")
    key_on_last_drawn(axes)
    fig.suptitle(f"Mean over seeds, {other.config['report']['confidence']:.0%} t band")
    return _save(fig, path, plt)


def write_comparison(base_dir: Path, other_dir: Path, out: Path | None = None) -> Path:
    """Compare two sweep output folders; returns COMPARE.md (in `out`, default
    OTHER/compare_<BASE folder name>)."""
    from ism_lab.errors import UserError
    from ism_lab.report.write import csv_text

    from ism_lab.report.from_tables import can_rerender, load_tables

    def either(folder: Path) -> SweepData:  # a committed sweep (docs/results/*): from its tables
        return load_tables(folder, (folder / "REPORT.md").read_text()) if can_rerender(folder) else load(folder)

    base, other = either(Path(base_dir)), either(Path(other_dir))
    if base.out.resolve() == other.out.resolve():
        raise UserError(f"compare needs two different sweeps; both are {base.out}")
    out = Path(out) if out else other.out / f"compare_{base.out.resolve().name}"
    rows = paired_rows(base, other)
    out.mkdir(parents=True, exist_ok=True)
    atomic_write_text(out / "compare.csv", csv_text(rows))
    fig = fig_compare(base, other, rows, out / "compare.png")
    path = out / "COMPARE.md"
    atomic_write_text(path, markdown(base, other, rows, fig.name if fig else None, out))
    return path
