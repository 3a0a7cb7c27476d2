"""Sweeps with evaluation conditions (`conditions:`, ism_lab/sweep/conditions.py) and
`--reuse`: trained policies of another sweep evaluated under a grid of network faults
and on other layouts, with tables and a figure in REPORT.md, nothing trained twice; and
`ism-lab compare`: two sweeps' policies under the same conditions, side by side."""

import csv
import json
from pathlib import Path

import pytest

from ism_lab.cli import main
from ism_lab.errors import UserError
from ism_lab.sweep.config import load_sweep
from ism_lab.sweep.plan import plan

from tests.sweep_helpers import make_trial

REPO = Path(__file__).resolve().parent.parent
QUICK = REPO / "static_configs" / "experiments" / "paper_quick.yaml"


def sweep_file(tmp_path, conditions: str, name="cond", robots=(3, 4, 5)) -> Path:
    """The quick sweep with these conditions; its Table II evaluation with the team sizes
    `robots` only (these tests read the conditions' rows, each Table II row is a rollout)."""
    text = QUICK.read_text().replace("name: paper_quick", f"name: {name}").replace(
        "experiment: default.yaml", f"experiment: {REPO / 'static_configs/experiments/default.yaml'}")
    assert "robots: [3, 4, 5]" in text
    text = text.replace("robots: [3, 4, 5]", f"robots: {list(robots)}")
    f = tmp_path / f"{name}.yaml"
    f.write_text(text + conditions)
    return f


GRID_AND_OCCLUSION = """
conditions:
  - grid:
      comm.drop: [0.0, 0.9]
      comm.delay: [0, 3]
    modes: [shared]
    robots: 3
  - grid:
      world.sensing.occlusion: [true]
    robots: 3
"""


def test_bad_conditions_are_refused_before_anything_runs(tmp_path):
    for text, needle in (("\nconditions: {grid: {ppo.beta: [0.1]}}\n", "conditions cannot change 'ppo.beta'"),
                         ("\nconditions: {grid: {comm.drop: [1.5]}}\n", "comm.drop"),
                         ("\nconditions: {grid: {layout: [nowhere]}}\n", "unknown layout 'nowhere'"),
                         ("\nconditions: {grid: {comm.delay: []}}\n", "lists no values")):
        with pytest.raises(UserError, match=needle):
            load_sweep(sweep_file(tmp_path, text))


def read_csv(path):
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


@pytest.mark.slow
def test_conditions_evaluate_reused_policies_and_report_them(tmp_path, capsys):
    # another sweep's trained trials (the quick budget), never trained again here
    # (3000 steps are not a whole number of updates of 512: a run ends at 3072, as the
    # paper's 2.5 M end at 2,508,800)
    source = tmp_path / "paper"
    trained = load_sweep(quick=True, layouts=["office"], modes=["local", "shared"], seeds=1, steps=3000)
    for mode in ("local", "shared"):
        make_trial(trained, source, "office", mode, 0)
    f = sweep_file(tmp_path, GRID_AND_OCCLUSION, robots=[3])
    out = tmp_path / "cond"
    sweep = load_sweep(f, layouts=["office"], modes=["local", "shared"], seeds=1, steps=3000)
    assert {t.action for t in plan(sweep, out) if t.kind == "trial"} == {"fresh"}
    rc = main(["reproduce", "--config", str(f), "--layouts", "office", "--modes", "local", "shared", "--seeds", "1",
               "--steps", "3000", "--cpus", "2", "--reuse", str(source), "--out", str(out)])
    stdout = capsys.readouterr().out
    assert rc == 0, stdout[-3000:]
    assert "took 2 trained trial(s)" in stdout and "2 to evaluate only" in stdout
    assert "office_shared_seed0 (fresh)" not in stdout and "office_local_seed0 (fresh)" not in stdout
    shared = json.loads((out / "runs" / "office_shared_seed0" / "eval.json").read_text())
    local = json.loads((out / "runs" / "office_local_seed0" / "eval.json").read_text())
    # the network is ISM-Shared's: Local runs only the occlusion condition
    assert [c["set"] for c in local["conditions"]] == [{"world.sensing.occlusion": True}]
    got = {(c["set"]["comm.drop"], c["set"]["comm.delay"]): c for c in shared["conditions"] if "comm.drop" in c["set"]}
    assert set(got) == {(0.0, 0), (0.0, 3), (0.9, 0), (0.9, 3)} and all(c["n_robots"] == 3 for c in got.values())
    # the policies came from the source, byte for byte
    assert (out / "runs" / "office_shared_seed0" / "policy.pt").read_bytes() == \
        (source / "runs" / "office_shared_seed0" / "policy.pt").read_bytes()

    rows = read_csv(out / "tables" / "conditions.csv")
    assert len(rows) == 6 and {r["method"] for r in rows if "comm.drop" in r["condition"]} == {"shared"}
    report = (out / "REPORT.md").read_text()
    assert "## Evaluation conditions" in report and "comm.drop=0.9, comm.delay=3" in report
    # what the team observes: the share of the items at least one robot sees, per method
    cov = read_csv(out / "tables" / "coverage.csv")
    assert {r["method"] for r in cov} == {"local", "shared"}
    assert all(0 < float(r["coverage_packages_pct"]) < 100 for r in cov) and "### What the team observes" in report
    png = (out / "figures" / "network.png").read_bytes()
    assert png[:8] == b"\x89PNG\r\n\x1a\n"
    # a rerun has nothing left to do
    assert main(["reproduce", "--config", str(f), "--layouts", "office", "--modes", "local", "shared",
                 "--seeds", "1", "--out", str(out), "--report-only"]) == 0
    assert all(t.action == "skip" for t in plan(sweep, out))

    # the same conditions on ISM-Shared trained over a lossy network (Local has no radio:
    # its policy is the source's again), then `ism-lab compare` the two sweeps
    lossy = tmp_path / "cond_drop"
    assert main(["reproduce", "--config", str(f), "--layouts", "office", "--modes", "local", "shared",
                 "--seeds", "1", "--steps", "3000", "--cpus", "2", "--set", "comm.drop=0.5",
                 "--reuse", str(source), "--out", str(lossy)]) == 0
    assert (lossy / "runs" / "office_local_seed0" / "policy.pt").read_bytes() == \
        (source / "runs" / "office_local_seed0" / "policy.pt").read_bytes()
    assert (lossy / "runs" / "office_shared_seed0" / "policy.pt").read_bytes() != \
        (source / "runs" / "office_shared_seed0" / "policy.pt").read_bytes()
    assert main(["compare", str(out), str(lossy)]) == 0
    cmp_dir = lossy / "compare_cond"
    rows = read_csv(cmp_dir / "compare.csv")
    # Local's policies are the same in both sweeps: no row for them; ISM-Shared's 5 conditions
    assert {r["method"] for r in rows} == {"shared"} and len(rows) == 5
    other = json.loads((lossy / "runs" / "office_shared_seed0" / "eval.json").read_text())
    for r in rows:
        base_score = next(c["episode_reward"] for c in shared["conditions"] if c["condition"] == r["condition"])
        other_score = next(c["episode_reward"] for c in other["conditions"] if c["condition"] == r["condition"])
        assert float(r["difference"]) == pytest.approx(other_score - base_score)
    text = (cmp_dir / "COMPARE.md").read_text()
    assert "comm.drop=0.5" in text and "| office | ISM-Shared | comm.drop=0.9, comm.delay=3 | 1 / 1 |" in text
    assert (cmp_dir / "compare.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert main(["compare", str(out), str(out)]) == 2      # one sweep against itself says nothing
    assert not (out / "compare_cond").exists()


def test_compare_refuses_what_is_not_two_sweeps(tmp_path, capsys):
    (tmp_path / "empty").mkdir()
    assert main(["compare", str(tmp_path / "empty"), str(tmp_path / "empty")]) == 2
    assert "holds no sweep (no sweep.json)" in capsys.readouterr().err
    assert list((tmp_path / "empty").iterdir()) == []


@pytest.mark.slow
def test_a_layout_grid_gives_the_transfer_table(tmp_path, quick_trial):
    source = tmp_path / "paper"
    quick_trial(source, "open", "shared", 0)
    f = sweep_file(tmp_path, "\nconditions:\n  grid: {layout: [open, office]}\n  robots: 4\n", name="transfer",
                   robots=[4])
    out = tmp_path / "transfer"
    assert main(["reproduce", "--config", str(f), "--layouts", "open", "--modes", "shared", "--seeds", "1",
                 "--cpus", "1", "--reuse", str(source), "--out", str(out)]) == 0
    report = (out / "REPORT.md").read_text()
    assert "**Layout transfer, ISM-Shared**" in report and "| trained on | open | office |" in report
