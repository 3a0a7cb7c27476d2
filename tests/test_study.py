"""`ism-lab compare --study`: a declared family of sweep comparisons (ism_lab/report/study.py),
its primary endpoint Holm-corrected across the whole family, on real (tiny) sweeps: a base
and an arm trained with a schedule, over the same seeds."""

import contextlib
import io
import json
import math
import shutil
from pathlib import Path

import pytest

from ism_lab.cli import main
from ism_lab.report.stats import holm

from tests.sweep_helpers import read_csv, tiny_sweep_text

CONDITIONS = """
conditions:
  - grid: {layout: [open]}
    robots: 4
  - grid: {layout: [open]}
    robots: 3
"""
STUDY = """\
name: tiny
question: "Does a learning rate 100 times as high change the score?"
primary: {robots: 4}
comparisons:
  - {name: first, base: base, other: arm, question: "a faster learner?"}
  - {name: again, base: base, other: arm, question: "the same arm again (a family of two)"}
"""


def _sweep_file(tmp: Path) -> Path:
    text = tiny_sweep_text("tiny").replace("baselines: [random, greedy]", "baselines: []")
    f = tmp / "tiny.yaml"
    f.write_text(text + CONDITIONS)
    return f


def _reproduce(f: Path, out: Path, *extra: str) -> None:
    args = ["reproduce", "--config", str(f), "--layouts", "open", "--modes", "local", "--steps", "1024"]
    with contextlib.redirect_stdout(io.StringIO()) as stdout:
        rc = main([*args, "--cpus", "1", *extra, "--out", str(out)])
    assert rc == 0, stdout.getvalue()[-3000:]


@pytest.fixture(scope="module")
def root(tmp_path_factory):
    """A base sweep and its arm, two seeds each, trained once for the tests below. The arm
    learns 100 times as fast: two updates of a tiny run leave a policy close to its
    initial weights, which the seed makes the same on both sides, so a gentler arm (a
    schedule) would score the same to the last digit and test nothing."""
    tmp = tmp_path_factory.mktemp("study")
    f = _sweep_file(tmp)
    _reproduce(f, tmp / "sweeps" / "base")
    _reproduce(f, tmp / "sweeps" / "arm", "--set", "ppo.learning_rate=0.03")
    (tmp / "study.yaml").write_text(STUDY)
    return tmp


@pytest.mark.slow
def test_the_primary_endpoint_is_one_family_across_the_comparisons(root):
    out = root / "out"
    assert (
        main(["compare", "--study", str(root / "study.yaml"), "--root", str(root / "sweeps"), "--out", str(out)]) == 0
    )
    rows = read_csv(out / "study.csv")
    primary = [r for r in rows if r["endpoint"] == "primary"]
    secondary = [r for r in rows if r["endpoint"] == "secondary"]
    # one primary row per comparison and method: the policy in its own layout with the study's team
    assert [(r["comparison"], r["method"], r["robots"]) for r in primary] == [
        ("first", "local", "4"),
        ("again", "local", "4"),
    ]
    # the other team size is secondary
    assert [(r["comparison"], r["robots"]) for r in secondary] == [("first", "3"), ("again", "3")]
    for r in primary:
        # the team score: the conditions' score per robot and episode times the team of 4
        assert float(r["team_difference"]) == pytest.approx(4 * float(r["difference"]))
        assert r["seeds_base"] == r["seeds_other"] == "2"
    # Holm across the family of two, not within each comparison
    p = [float(r["difference_p"]) for r in primary]
    assert all(math.isfinite(x) and x < 0.5 for x in p), p  # a family of two doubles p: it must show
    expected = holm(p)
    assert [float(r["difference_p_family_holm"]) for r in primary] == pytest.approx(list(expected))
    assert float(primary[0]["difference_p_family_holm"]) == pytest.approx(min(1.0, 2 * p[0]))
    text = (out / "STUDY.md").read_text()
    assert "One family of 2 comparisons" in text and "Incomplete" not in text
    assert any(v in text for v in ("does not matter at this power", "helps", "hurts"))


@pytest.mark.slow
def test_a_study_with_a_trial_missing_says_it_is_incomplete(root, tmp_path):
    sweeps = tmp_path / "sweeps"
    shutil.copytree(root / "sweeps", sweeps)
    shutil.rmtree(sweeps / "arm" / "runs" / "open_local_seed1")
    out = tmp_path / "out"
    assert main(["compare", "--study", str(root / "study.yaml"), "--root", str(sweeps), "--out", str(out)]) == 0
    text = (out / "STUDY.md").read_text()
    assert "**Incomplete: not yet the declared study.**" in text and "2 / 1 of 2 seeds" in text


def test_a_bad_study_is_one_message_and_writes_nothing(tmp_path, capsys):
    bad = tmp_path / "bad.yaml"
    bad.write_text(STUDY.replace("primary: {robots: 4}", "primary: {robots: 4, actions: sampled}"))
    assert main(["compare", "--study", str(bad), "--root", str(tmp_path), "--out", str(tmp_path / "o")]) == 2
    assert "actions" in capsys.readouterr().err and not (tmp_path / "o").exists()
    (tmp_path / "good.yaml").write_text(STUDY)
    assert main(["compare", "--study", str(tmp_path / "good.yaml"), "--root", str(tmp_path)]) == 2
    assert "holds no sweep.json" in capsys.readouterr().err
    assert main(["compare", "--study", str(tmp_path / "good.yaml"), "a", "b"]) == 2
    assert "not both" in capsys.readouterr().err


@pytest.mark.slow
def test_each_team_size_of_a_condition_is_its_own_row(root, tmp_path):
    # the base sweep runs the same grid with teams of 4 and 3: its report and `compare`
    # show one row for each, with that team's own score (they were once one row, labelled
    # with the first team, scored with the last)
    base = root / "sweeps" / "base"
    evaluated = {}
    for run in sorted((base / "runs").iterdir()):
        for c in json.loads((run / "eval.json").read_text())["conditions"]:
            evaluated.setdefault(c["n_robots"], []).append(c["episode_reward"])  # per robot and episode
    assert set(evaluated) == {3, 4}
    rows = read_csv(base / "tables" / "conditions.csv")
    assert sorted(r["robots"] for r in rows) == ["3", "4"]
    for r in rows:
        assert float(r["score"]) == pytest.approx(sum(evaluated[int(r["robots"])]) / 2)
    report = (base / "REPORT.md").read_text()
    assert (
        "| open | Local-MARL | layout=open | 4 | 2 |" in report
        and "| open | Local-MARL | layout=open | 3 | 2 |" in report
    )
    out = tmp_path / "cmp"
    assert main(["compare", str(base), str(root / "sweeps" / "arm"), "--out", str(out)]) == 0
    text = (out / "COMPARE.md").read_text()
    assert (
        "| open | Local-MARL | layout=open | 4 | 2 / 2 |" in text
        and "| open | Local-MARL | layout=open | 3 | 2 / 2 |" in text
    )
