"""A sweep declares its primary endpoint before it runs; the report leads with it,
Holm-corrected over the declared family; a committed report is rebuilt from its tables.
(The quick sweep end to end, with its report, is in test_reproduce.py.)"""

from __future__ import annotations

import csv
import shutil
from pathlib import Path

import pytest

from ism_lab.errors import UserError
from ism_lab.report.from_tables import rerender
from ism_lab.sweep.config import load_sweep

REPO = Path(__file__).resolve().parent.parent
EXPERIMENTS = REPO / "static_configs" / "experiments"
QUICK = EXPERIMENTS / "paper_quick.yaml"
SWEEPS = sorted(p for p in EXPERIMENTS.glob("*.yaml") if "modes:" in p.read_text())


def quick_with(tmp_path, old: str, new: str) -> Path:
    text = QUICK.read_text().replace("experiment: default.yaml", f"experiment: {EXPERIMENTS / 'default.yaml'}")
    assert old in text, old
    f = tmp_path / "sweep.yaml"
    f.write_text(text.replace(old, new))
    return f


@pytest.mark.parametrize("path", SWEEPS, ids=lambda p: p.stem)
def test_every_sweep_config_declares_its_primary_endpoint(path):
    sweep = load_sweep(path)
    primary = sweep.config.primary
    assert primary is not None and primary.question
    assert sweep.departures == []  # each file runs as it declares


@pytest.mark.parametrize(
    "old, new, needle",
    [
        ("  versus: local", "  versus: mappo", "primary.versus 'mappo' is not one of the sweep's modes"),
        ("  episodes: 4", "  episodes: 50", "primary.episodes is 50 but eval.steps 400 / episode length 100 gives 4"),
        (
            "  robots: 4                     # the training team",
            "  robots: 7",
            "primary.robots 7 is not one of eval.robots",
        ),
        ("  actions: sampled\n  policy", "  policy", "declare its actions"),
        ("  measure: team_score", "  measure: condition_change", "no versus"),
        ("  family: sweep", "  family: everything", "family"),
    ],
)
def test_a_bad_declaration_is_refused_with_a_clear_message(tmp_path, old, new, needle):
    with pytest.raises(UserError, match=needle.replace("(", r"\(").replace(")", r"\)")):
        load_sweep(quick_with(tmp_path, old, new))


def test_a_sweep_without_a_declaration_is_refused(tmp_path):
    text = QUICK.read_text()
    f = quick_with(tmp_path, text[text.index("# The one number") :], "")
    with pytest.raises(UserError, match="declares no primary endpoint: add a `primary:` section"):
        load_sweep(f)


def test_flags_that_narrow_the_sweep_are_departures_not_errors():
    sweep = load_sweep(QUICK, modes=["shared"], eval_steps=100)
    assert sweep.departures == [
        "the reference mode 'local' is not among the modes run",
        "1 episodes per seed were evaluated, not the declared 4",
    ]
    assert sweep.describe(".")["primary_departures"] == sweep.departures


def _rows(path):
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


def test_a_committed_report_is_rebuilt_from_its_tables(tmp_path):
    """baselines_office_occlusion10 from its committed runs.csv and evaluations.csv: the
    primary endpoint first, Welch's p of MAPPO against Local 0.054 (the issue's figure),
    Holm over the three comparisons, and the sections the tables cannot give kept."""
    folder = tmp_path / "b10"
    shutil.copytree(REPO / "docs" / "results" / "baselines_office_occlusion10", folder)
    report = rerender(folder).read_text()
    assert (
        report.index("## Primary endpoint")
        < report.index("## What was run")
        < report.index("## The claim, checked (secondary)")
    )
    assert "Family**: all comparisons of the sweep (3 in all)" in report
    rows = {r["method"]: r for r in _rows(folder / "tables" / "primary.csv")}
    assert set(rows) == {"shared", "mappo", "commnet"}
    mappo = rows["mappo"]
    assert float(mappo["difference_p"]) == pytest.approx(0.054, abs=5e-4)
    assert float(mappo["p_holm"]) == pytest.approx(min(1.0, 3 * float(mappo["difference_p"])))
    assert mappo["verdict"] == "not resolved"
    assert "Wall time: 2h01m" in report  # What was run: as first written
    # the same tables give the same report
    assert rerender(folder).read_text() == report


def test_a_folder_without_tables_or_report_says_so(tmp_path):
    (tmp_path / "tables").mkdir()
    with pytest.raises(UserError, match="neither sweep.json nor a REPORT.md"):
        rerender(tmp_path)


def test_a_pilot_declares_its_stopping_rule():
    from pydantic import ValidationError

    from ism_lab.sweep.endpoint import PrimaryEndpoint

    ok = PrimaryEndpoint(question="when?", measure="converged_budget", tail=0.2, gain=0.02)
    assert "the last 20% of training gains under 2% of the reward" in ok.words()
    with pytest.raises(ValidationError, match="needs its stopping rule: declare gain"):
        PrimaryEndpoint(question="when?", measure="converged_budget", tail=0.2)
    with pytest.raises(ValidationError, match="stopping rule of measure 'converged_budget' only"):
        PrimaryEndpoint(question="?", measure="final_reward", versus="local", tail=0.2, gain=0.02)
