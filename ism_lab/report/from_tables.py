"""A committed report rebuilt from its committed tables, when the run folders are gone.

    ism-lab reproduce --config static_configs/experiments/baselines.yaml \\
        --out docs/results/baselines --report-only      # a folder with tables/, no sweep.json

`docs/results/*/` hold each sweep's REPORT.md, figures and tables, not its run folders.
`tables/runs.csv` (one row per trial: its max and final training reward) and
`tables/evaluations.csv` (one row per policy, team size, actions and seed) are all the
per-seed numbers the statistics need, so the primary endpoint, the claim, Table I,
Table II, coverage, radio and Fig. 4 are recomputed from them with today's statistics.
Three parts are not per-seed in the tables and are kept as first written, and the
report says so: "What was run" (the invocations and machine are in sweep.json, not
committed), Fig. 3 (the training curves are in the run folders' metrics) and the
evaluation conditions (only their summaries, `conditions.csv`, were committed; a report
written since keeps the per-seed rows in `tables/condition_evaluations.csv`, and then
they are recomputed too).
"""

from __future__ import annotations

import ast
import csv
import re
from pathlib import Path

from ism_lab.errors import UserError
from ism_lab.files import atomic_write_text
from ism_lab.report import conditions as cond_report
from ism_lab.report.data import SweepData, paper_numbers

KEPT = "kept as first written"
NOTE = f"*This section is {KEPT}"


def _value(v: str):
    if v == "":
        return None
    for kind in (int, float):
        try:
            return kind(v)
        except ValueError:
            pass
    return v


def read_table(path: Path) -> list[dict]:
    with open(path, newline="") as f:
        return [{k: _value(v) for k, v in row.items()} for row in csv.DictReader(f)]


def sections(markdown: str) -> dict[str, list[str]]:
    """A report's '## ' sections by title (each with its heading line)."""
    out: dict[str, list[str]] = {}
    title = None
    for line in markdown.splitlines():
        if line.startswith("## "):
            title = line[3:].strip()
            out[title] = []
        if title is not None:
            out[title].append(line)
    return out


def _config_file(old: str) -> str:
    m = re.search(r"Sweep config: `([^`]+)`", old)
    if not m:
        raise UserError("the committed REPORT.md does not name its sweep config")
    name = m.group(1)
    return name if "/" in name else f"static_configs/experiments/{name}"


def load_tables(folder: Path, old_report: str) -> SweepData:
    """SweepData from the committed tables, the sweep as its config file declares it,
    narrowed to the layouts, modes, seeds and evaluation length the tables hold (so
    the report names each way the run departed from its declaration)."""
    from ism_lab.sweep.config import load_sweep

    runs = read_table(folder / "tables" / "runs.csv")
    evals = read_table(folder / "tables" / "evaluations.csv")
    if not runs:
        raise UserError(f"{folder}/tables/runs.csv holds no trials")
    seeds = sorted({r["seed"] for r in runs})
    config = _config_file(old_report)
    declared = load_sweep(config)
    layouts = [
        lay for lay in map(lambda x: Path(x).stem, declared.config.layouts) if any(r["layout"] == lay for r in runs)
    ]
    layouts += [lay for lay in dict.fromkeys(r["layout"] for r in runs) if lay not in layouts]
    modes: list[str] = [m for m in declared.config.modes if any(r["method"] == m for r in runs)]
    trained = [e for e in evals if e["source"] == "trained"]
    eval_steps = trained[0]["eval_steps"] if trained else None
    sweep = load_sweep(config, seeds=seeds[-1] + 1 - seeds[0], layouts=layouts, modes=modes, eval_steps=eval_steps)
    sweep.config.first_seed = seeds[0]
    described = sweep.describe(folder)
    data = SweepData(folder, described, runs=runs, evals=evals)
    at = folder / "tables" / "checkpoint_evaluations.csv"
    data.checkpoint_evals = read_table(at) if at.is_file() else []
    per_seed = folder / "tables" / "condition_evaluations.csv"
    if per_seed.is_file():
        data.conditions = [
            {**r, "set": ast.literal_eval(r["set"]) if isinstance(r.get("set"), str) else r.get("set")}
            for r in read_table(per_seed)
        ]
    elif (folder / "tables" / "conditions.csv").is_file():
        data.conditions = own_setting_conditions(data, read_table(folder / "tables" / "conditions.csv"))
    return data


def own_setting_conditions(data: SweepData, summary: list[dict]) -> list[dict]:
    """Per-seed rows of the conditions that are the own setting again (e.g. `layout: [open]`
    for policies trained on open, kept so `ism-lab compare` can pair two sweeps): their
    summary shows a change of exactly 0 [0, 0] on every seed, so each seed's score there
    is its own evaluation's, which evaluations.csv holds. Other conditions' per-seed rows
    are not in the tables: None when any condition is of that kind (all or nothing, so a
    report never mixes recomputed and first-written rows in one table)."""
    rows = []
    actions = data.config["report"]["actions"]
    for c in summary:
        same = all(c.get(k) == 0 for k in ("vs_own", "vs_own_low", "vs_own_high")) and c.get("vs_own_n") == c["seeds"]
        if not same:
            return []
        own = [
            e
            for e in data.evals
            if e["layout"] == c["layout"]
            and e["method"] == c["method"]
            and e["source"] == "trained"
            and e["n_robots"] == c["robots"]
            and e["actions"] == actions
        ]
        if len(own) != c["seeds"]:
            return []
        rows += [{**e, "condition": c["condition"], "set": ast.literal_eval(c["set"])} for e in own]
    return rows


def rerender(folder: Path) -> Path:
    """Rebuild folder/REPORT.md (and the recomputable tables and Fig. 4) from the
    committed tables; returns REPORT.md."""
    from ism_lab.report.figures import fig4_score_per_robot
    from ism_lab.report.markdown import render
    from ism_lab.report.primary import primary_rows
    from ism_lab.report.tables import claims, coverage_table, radio_table, table1, table2
    from ism_lab.report.write import checkpoint_tables, csv_text

    folder = Path(folder)
    path = folder / "REPORT.md"
    if not path.is_file():
        raise UserError(f"{folder} holds neither sweep.json nor a REPORT.md to rebuild from its tables")
    old = path.read_text()
    parts = sections(old)
    data = load_tables(folder, old)
    paper = paper_numbers()
    t1, t2 = table1(data, paper), table2(data, paper)
    cl, prim = claims(data, t2), primary_rows(data)
    cov, radio = coverage_table(data), radio_table(data)
    at_checkpoints = checkpoint_tables(data, paper)
    tables = folder / "tables"
    for name, rows in (
        ("table1", t1),
        ("table2", t2),
        ("primary", prim),
        ("claims", cl),
        ("coverage", cov),
        ("radio", radio),
    ):
        if rows or (tables / f"{name}.csv").is_file():
            atomic_write_text(tables / f"{name}.csv", csv_text(rows))
    for steps, rows in at_checkpoints:
        atomic_write_text(tables / f"table2_at_{steps}.csv", csv_text(rows))
    figures = "figures" if (folder / "figures").is_dir() else ""
    fig4_score_per_robot(data, t2, folder / figures / "fig4_score_per_robot.png")
    if data.conditions:
        rows = cond_report.condition_table(data)
        atomic_write_text(tables / "conditions.csv", csv_text(rows))
        cond_md = cond_report.markdown(data, rows, None)
    else:
        kept = [line for line in parts.get("Evaluation conditions", []) if not line.startswith(NOTE)]
        while len(kept) > 1 and not kept[1]:
            kept.pop(1)
        cond_md = (
            [
                kept[0],
                "",
                f"{NOTE}, with the percentile bootstrap intervals of then: the "
                "committed tables hold only its summary (`tables/conditions.csv`), not the per-seed rows a new "
                "interval needs.*",
                *kept[1:],
            ]
            if kept
            else []
        )
    if prim == [] and data.config["primary"]["measure"] == "condition_change" and not data.conditions:
        data.sweep["primary_departures"] = [
            *data.sweep.get("primary_departures", []),
            "its per-seed condition rows are not in the committed tables, so the "
            "primary endpoint cannot be recomputed here (see the conditions section)",
        ]
    what = parts.get("What was run") or []
    header = [
        "Rebuilt by `ism-lab reproduce --report-only` from the committed tables in `tables/` (`runs.csv`: one "
        "row per trial; `evaluations.csv`: one row per policy, team size, actions and seed), with Welch's "
        "intervals and Holm's correction; the run folders these came from are not in the repository, so "
        f"*What was run*, Fig. 3 and any evaluation conditions are {KEPT}. Every row names its run folder "
        "(`path`).",
        "",
    ]
    text = render(
        data,
        t1,
        t2,
        cl,
        paper,
        cond_md,
        cov,
        radio,
        prim,
        at_checkpoints,
        header=header,
        what_was_run=[*what] if what else [],
        figures=figures,
        fig3_note=f" ({KEPT}: its t band was a bootstrap band then)",
    )
    atomic_write_text(path, text)
    return path


def can_rerender(folder: Path) -> bool:
    folder = Path(folder)
    return not (folder / "sweep.json").is_file() and (folder / "tables" / "runs.csv").is_file()
