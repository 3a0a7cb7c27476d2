"""Sweeps with evaluation conditions (`conditions:`, ism_lab/sweep/conditions.py) and
`--reuse`: trained policies of another sweep evaluated under a grid of network faults
and on other layouts, with tables and a figure in REPORT.md, nothing trained twice; and
`ism-lab compare`: two sweeps' policies under the same conditions, side by side."""

import contextlib
import io
import json
from pathlib import Path
from types import SimpleNamespace

import pytest

from ism_lab.cli import main
from ism_lab.errors import UserError
from ism_lab.sweep.config import load_sweep
from ism_lab.sweep.plan import plan

from tests.sweep_helpers import make_trial, read_csv

REPO = Path(__file__).resolve().parent.parent
QUICK = REPO / "static_configs" / "experiments" / "paper_quick.yaml"


def sweep_file(tmp_path, conditions: str, name="cond", robots=(3, 4, 5)) -> Path:
    """The quick sweep with these conditions; its Table II evaluation with the team sizes
    `robots` only (these tests read the conditions' rows, each Table II row is a rollout),
    and every evaluation of 100 team decisions (sweep_helpers.EVAL_STEPS)."""
    text = (
        QUICK.read_text()
        .replace("name: paper_quick", f"name: {name}")
        .replace("experiment: default.yaml", f"experiment: {REPO / 'static_configs/experiments/default.yaml'}")
    )
    assert "robots: [3, 4, 5]" in text and "  steps: 400 " in text
    text = text.replace("robots: [3, 4, 5]", f"robots: {list(robots)}").replace("  steps: 400 ", "  steps: 100 ")
    # the declared endpoint follows: one episode of 100 decisions, the first team size
    assert "  episodes: 4\n" in text and "  robots: 4 " in text
    text = text.replace("  episodes: 4\n", "  episodes: 1\n").replace("  robots: 4 ", f"  robots: {robots[0]} ")
    f = tmp_path / f"{name}.yaml"
    f.write_text(text + conditions)
    return f


GRID_OCCLUSION_AND_LAYOUTS = """
conditions:
  - grid:
      comm.drop: [0.0, 0.9]
      comm.delay: [0, 3]
    modes: [shared]
    robots: 3
  - grid:
      world.sensing.occlusion: [true]
    robots: 3
  - grid: {layout: [open, office]}
    modes: [shared]
    robots: 3
"""


def test_bad_conditions_are_refused_before_anything_runs(tmp_path):
    for text, needle in (
        ("\nconditions: {grid: {ppo.beta: [0.1]}}\n", "conditions cannot change 'ppo.beta'"),
        ("\nconditions: {grid: {comm.drop: [1.5]}}\n", "comm.drop"),
        ("\nconditions: {grid: {layout: [nowhere]}}\n", "unknown layout 'nowhere'"),
        ("\nconditions: {grid: {comm.delay: []}}\n", "lists no values"),
    ):
        with pytest.raises(UserError, match=needle):
            load_sweep(sweep_file(tmp_path, text))


@pytest.fixture(scope="module")
def reused(tmp_path_factory):
    """Another sweep's trained trials (office, Local and ISM-Shared, the quick budget) and
    one sweep that evaluates them under GRID_OCCLUSION_AND_LAYOUTS, run once for the
    tests below, which read it (and write only into folders of their own)."""
    tmp = tmp_path_factory.mktemp("conditions")
    # 1000 steps are not a whole number of updates of 512: a run ends at 1024, as the
    # paper's 2.5 M end at 2,508,800
    source = tmp / "paper"
    trained = load_sweep(quick=True, layouts=["office"], modes=["local", "shared"], seeds=1, steps=1000)
    for mode in ("local", "shared"):
        make_trial(trained, source, "office", mode, 0)
    f = sweep_file(tmp, GRID_OCCLUSION_AND_LAYOUTS, robots=[3])
    out = tmp / "cond"
    sweep = load_sweep(f, layouts=["office"], modes=["local", "shared"], seeds=1, steps=1000)
    planned = {t.action for t in plan(sweep, out) if t.kind == "trial"}
    with contextlib.redirect_stdout(io.StringIO()) as stdout:
        rc = main(
            [
                "reproduce",
                "--config",
                str(f),
                "--layouts",
                "office",
                "--modes",
                "local",
                "shared",
                "--seeds",
                "1",
                "--steps",
                "1000",
                "--cpus",
                "1",
                "--reuse",
                str(source),
                "--out",
                str(out),
            ]
        )
    return SimpleNamespace(
        source=source, config=f, sweep=sweep, out=out, planned=planned, rc=rc, stdout=stdout.getvalue()
    )


@pytest.mark.slow
def test_conditions_evaluate_reused_policies_and_report_them(tmp_path, reused):
    # another sweep's trained trials, never trained again here
    source, f, sweep, out, stdout = reused.source, reused.config, reused.sweep, reused.out, reused.stdout
    assert reused.planned == {"fresh"}
    assert reused.rc == 0, stdout[-3000:]
    assert "took 2 trained trial(s)" in stdout and "2 to evaluate only" in stdout
    assert "office_shared_seed0 (fresh)" not in stdout and "office_local_seed0 (fresh)" not in stdout
    shared = json.loads((out / "runs" / "office_shared_seed0" / "eval.json").read_text())
    local = json.loads((out / "runs" / "office_local_seed0" / "eval.json").read_text())
    # the network is ISM-Shared's: Local runs only the occlusion condition
    assert [c["set"] for c in local["conditions"]] == [{"world.sensing.occlusion": True}]
    got = {(c["set"]["comm.drop"], c["set"]["comm.delay"]): c for c in shared["conditions"] if "comm.drop" in c["set"]}
    assert set(got) == {(0.0, 0), (0.0, 3), (0.9, 0), (0.9, 3)} and all(c["n_robots"] == 3 for c in got.values())
    # the policies came from the source, byte for byte
    assert (out / "runs" / "office_shared_seed0" / "policy.pt").read_bytes() == (
        source / "runs" / "office_shared_seed0" / "policy.pt"
    ).read_bytes()

    rows = read_csv(out / "tables" / "conditions.csv")  # ISM-Shared's 7, Local's occlusion
    assert len(rows) == 8 and {r["method"] for r in rows if "comm.drop" in r["condition"]} == {"shared"}
    report = (out / "REPORT.md").read_text()
    assert "## Evaluation conditions" in report and "comm.drop=0.9, comm.delay=3" in report
    # what the team observes: the share of the items at least one robot sees, per method
    cov = read_csv(out / "tables" / "coverage.csv")
    assert {r["method"] for r in cov} == {"local", "shared"}
    assert all(0 < float(r["coverage_packages_pct"]) < 100 for r in cov) and "### What the team observes" in report
    png = (out / "figures" / "network.png").read_bytes()
    assert png[:8] == b"\x89PNG\r\n\x1a\n"
    # a rerun has nothing left to do
    assert (
        main(
            [
                "reproduce",
                "--config",
                str(f),
                "--layouts",
                "office",
                "--modes",
                "local",
                "shared",
                "--seeds",
                "1",
                "--out",
                str(out),
                "--report-only",
            ]
        )
        == 0
    )
    assert all(t.action == "skip" for t in plan(sweep, out))

    # the same conditions on ISM-Shared trained over a lossy network (Local has no radio:
    # its policy is the source's again), then `ism-lab compare` the two sweeps
    lossy = tmp_path / "cond_drop"
    assert (
        main(
            [
                "reproduce",
                "--config",
                str(f),
                "--layouts",
                "office",
                "--modes",
                "local",
                "shared",
                "--seeds",
                "1",
                "--steps",
                "1000",
                "--cpus",
                "1",
                "--set",
                "comm.drop=0.5",
                "--reuse",
                str(source),
                "--out",
                str(lossy),
            ]
        )
        == 0
    )
    assert (lossy / "runs" / "office_local_seed0" / "policy.pt").read_bytes() == (
        source / "runs" / "office_local_seed0" / "policy.pt"
    ).read_bytes()
    assert (lossy / "runs" / "office_shared_seed0" / "policy.pt").read_bytes() != (
        source / "runs" / "office_shared_seed0" / "policy.pt"
    ).read_bytes()
    assert main(["compare", str(out), str(lossy)]) == 0
    cmp_dir = lossy / "compare_cond"
    rows = read_csv(cmp_dir / "compare.csv")
    # Local's policies are the same in both sweeps: no row for them; ISM-Shared's 7 conditions
    assert {r["method"] for r in rows} == {"shared"} and len(rows) == 7
    other = json.loads((lossy / "runs" / "office_shared_seed0" / "eval.json").read_text())
    for r in rows:
        base_score = next(c["episode_reward"] for c in shared["conditions"] if c["condition"] == r["condition"])
        other_score = next(c["episode_reward"] for c in other["conditions"] if c["condition"] == r["condition"])
        assert float(r["difference"]) == pytest.approx(other_score - base_score)
    text = (cmp_dir / "COMPARE.md").read_text()
    assert "comm.drop=0.5" in text and "| office | ISM-Shared | comm.drop=0.9, comm.delay=3 | 3 | 1 / 1 |" in text
    assert (cmp_dir / "compare.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert main(["compare", str(out), str(out)]) == 2  # one sweep against itself says nothing
    assert not (out / "compare_cond").exists()


def test_compare_refuses_what_is_not_two_sweeps(tmp_path, capsys):
    (tmp_path / "empty").mkdir()
    assert main(["compare", str(tmp_path / "empty"), str(tmp_path / "empty")]) == 2
    assert "holds no sweep (no sweep.json)" in capsys.readouterr().err
    assert list((tmp_path / "empty").iterdir()) == []


@pytest.mark.slow
def test_a_layout_grid_gives_the_transfer_table(reused):
    # the sweep above: ISM-Shared trained on the office, evaluated on the open floor and
    # the office (its own layout, the other conditions' base)
    assert reused.rc == 0, reused.stdout[-3000:]
    report = (reused.out / "REPORT.md").read_text()
    assert "**Layout transfer, ISM-Shared**" in report
    table = report.split("**Layout transfer, ISM-Shared**")[1].split("\n\n")[1].splitlines()
    assert table[0] == "| trained on | open | office |" and table[2].startswith("| office | ")  # one row
    assert len(table) == 3
    shared = json.loads((reused.out / "runs" / "office_shared_seed0" / "eval.json").read_text())
    assert [c["set"] for c in shared["conditions"] if "layout" in c["set"]] == [
        {"layout": "open"},
        {"layout": "office"},
    ]
