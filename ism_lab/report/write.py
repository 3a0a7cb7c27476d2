"""Writing a sweep's report into its output folder:

    OUT/REPORT.md
    OUT/results.json                 everything below, plus the sweep and its invocations
    OUT/tables/runs.csv              one row per trained run (path column: its folder)
    OUT/tables/evaluations.csv       one row per (policy, team size, actions, seed)
    OUT/tables/table1.csv            per layout x method
    OUT/tables/table2.csv            per team size x layout x method x actions
    OUT/tables/primary.csv           the declared primary endpoint's comparisons, Holm-corrected
    OUT/tables/claims.csv            ISM vs Local, training and transfer, with verdicts (secondary)
    OUT/tables/coverage.csv          per layout x method: the share of the items the team observes
    OUT/tables/radio.csv             per layout x method: bytes per robot per decision on the radio
    OUT/tables/conditions.csv        per layout x method x evaluation condition (if the sweep has any)
    OUT/tables/condition_evaluations.csv  the same per seed: what a report rebuilt from tables needs
    OUT/figures/fig3_training_curves.png, fig4_score_per_robot.png, network.png (conditions on comm.drop)

Everything is recomputed from the run folders on every call, so the report of a rerun,
or of a sweep still running (`ism-lab reproduce --report-only`), is always current.
"""

from __future__ import annotations


import csv
import dataclasses
import io
import json
from pathlib import Path

from ism_lab.report import conditions
from ism_lab.report.data import SweepData, load, paper_numbers
from ism_lab.report.markdown import render
from ism_lab.report.primary import primary_rows
from ism_lab.report.tables import claims, coverage_table, radio_table, table1, table2
from ism_lab.files import atomic_write_text, json_ready, json_value


def csv_text(rows: list[dict]) -> str:
    buf = io.StringIO()
    if rows:
        cols = list(dict.fromkeys(k for r in rows for k in r))
        w = csv.DictWriter(buf, fieldnames=cols)
        w.writeheader()
        for r in rows:
            w.writerow({k: "" if json_value(r.get(k)) is None else json_value(r.get(k)) for k in cols})
    return buf.getvalue()


def checkpoint_tables(data: SweepData, paper: dict) -> list[tuple[int, list[dict]]]:
    """Table II of the trials' checkpoints at each of eval.checkpoints' steps (the paper's
    2.5 M beside a longer budget), computed as the final policies' is; the scripted
    baselines stay as they are (they do not train)."""
    out = []
    for at in sorted({e["at"] for e in data.checkpoint_evals}):
        then = [e for e in data.checkpoint_evals if e["at"] == at] + [
            e for e in data.evals if e["source"] == "scripted"
        ]
        out.append((at, table2(dataclasses.replace(data, evals=then), paper)))
    return out


def write_report(out: Path) -> Path:
    """Recompute every table and figure from the run folders in `out`; returns REPORT.md."""
    from ism_lab.report.figures import fig3_training_curves, fig4_score_per_robot

    out = Path(out)
    data = load(out)
    paper = paper_numbers()
    t1, t2 = table1(data, paper), table2(data, paper)
    cl = claims(data, t2)
    prim = primary_rows(data)
    at_checkpoints = checkpoint_tables(data, paper)
    cov = coverage_table(data)
    radio = radio_table(data)
    tables = out / "tables"
    tables.mkdir(parents=True, exist_ok=True)
    for name, rows in (
        ("runs", data.runs),
        ("evaluations", data.evals),
        ("table1", t1),
        ("table2", t2),
        ("primary", prim),
        ("claims", cl),
        ("coverage", cov),
        ("radio", radio),
    ):
        atomic_write_text(tables / f"{name}.csv", csv_text(rows))
    for at, rows in at_checkpoints:
        atomic_write_text(tables / f"table2_at_{at}.csv", csv_text(rows))
    if data.checkpoint_evals:
        atomic_write_text(tables / "checkpoint_evaluations.csv", csv_text(data.checkpoint_evals))
    fig3_training_curves(data, out / "figures" / "fig3_training_curves.png")
    fig4_score_per_robot(data, t2, out / "figures" / "fig4_score_per_robot.png")
    cond = conditions.condition_table(data)
    if cond:
        atomic_write_text(tables / "conditions.csv", csv_text(cond))
        atomic_write_text(tables / "condition_evaluations.csv", csv_text(data.conditions))
    fig = conditions.fig_network(data, cond, out / "figures" / "network.png")
    results = {
        "sweep": data.sweep,
        "runs": data.runs,
        "evaluations": data.evals,
        "table1": t1,
        "table2": t2,
        "primary": prim,
        "claims": cl,
        "coverage": cov,
        "radio": radio,
        "conditions": cond,
        "checkpoint_evaluations": data.checkpoint_evals,
        "table2_at_checkpoints": {str(at): rows for at, rows in at_checkpoints},
        "missing": data.missing,
        "paper": paper,
    }
    atomic_write_text(out / "results.json", json.dumps(json_ready(results), indent=1) + "\n")
    path = out / "REPORT.md"
    cond_md = conditions.markdown(data, cond, fig.relative_to(out).as_posix() if fig else None)
    atomic_write_text(path, render(data, t1, t2, cl, paper, cond_md, cov, radio, prim, at_checkpoints))
    return path
