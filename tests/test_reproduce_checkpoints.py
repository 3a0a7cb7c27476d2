"""A sweep that trains past the paper's budget evaluates the trials' checkpoint at that
budget too (`eval.checkpoints`), and its report gives Table II at both side by side: the
checkpoint survives the sweep's copy of the run folder (which keeps only the newest
otherwise), and a checkpoint the trials will not have is refused before anything runs."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from ism_lab.cli import main
from ism_lab.errors import UserError
from ism_lab.sweep.config import load_sweep

from tests.sweep_helpers import read_csv, tiny_sweep_text


def sweep_file(tmp_path, checkpoints: str, keep: int = 2) -> Path:
    """The quick sweep (4,096 steps, a checkpoint every 2,048), evaluated with the
    training team for one episode, asking for the checkpoints `checkpoints`."""
    text = (
        tiny_sweep_text("at_checkpoints")
        .replace("  seed_offset: 100000", f"  seed_offset: 100000\n  checkpoints: {checkpoints}")
        .replace("  ppo.torch_threads: 1", f"  ppo.torch_threads: 1\n  ppo.keep_checkpoints: {keep}")
    )
    assert f"checkpoints: {checkpoints}" in text and "keep_checkpoints" in text
    f = tmp_path / "at_checkpoints.yaml"
    f.write_text(text)
    return f


def test_a_checkpoint_the_trials_will_not_have_is_refused(tmp_path):
    with pytest.raises(UserError, match=r"checkpoint at 1,000 agent steps.*every ppo.checkpoint_interval = 2,048"):
        load_sweep(sweep_file(tmp_path, "[1000]"))
    with pytest.raises(UserError, match=r"at 4,096 agent steps.*below the budget"):
        load_sweep(sweep_file(tmp_path, "[4096]"))
    with pytest.raises(UserError, match=r"keeps only its newest ppo.keep_checkpoints = 1.*at least 2"):
        load_sweep(sweep_file(tmp_path, "[2048]", keep=1))


@pytest.mark.slow
def test_the_checkpoint_at_a_budget_is_kept_evaluated_and_reported_beside_the_final_policy(tmp_path):
    f, out = sweep_file(tmp_path, "[2048]"), tmp_path / "sweep"
    argv = ["reproduce", "--config", str(f), "--layouts", "open", "--modes", "local", "shared", "--seeds", "1"]
    assert main([*argv, "--cpus", "1", "--out", str(out)]) == 0
    for mode in ("local", "shared"):
        run = out / "runs" / f"open_{mode}_seed0"
        kept = sorted(int(p.stem.split("_")[-1]) for p in (run / "checkpoints").glob("ckpt_*.pt"))
        assert kept[0] == 2048 and kept[-1] >= 4096, kept  # the budget's checkpoint and the newest
        record = json.loads((run / "eval.json").read_text())
        (at,) = record["checkpoints"]
        assert at["wanted"] == 2048 and at["policy_steps"] == 2048
        assert {(r["policy"], r["actions"], r["n_robots"]) for r in at["rows"]} == {
            ("trained", "deterministic", 4),
            ("trained", "sampled", 4),
        }
        assert record["policy_steps"] >= 4096 and at["rows"] != record["rows"]  # another policy, other numbers
    rows = read_csv(out / "tables" / "table2_at_2048.csv")
    assert {r["method"] for r in rows} >= {"local", "shared", "random", "greedy"}
    evaluated = read_csv(out / "tables" / "checkpoint_evaluations.csv")
    assert {(r["method"], r["policy_steps"]) for r in evaluated} == {("local", "2048"), ("shared", "2048")}
    report = (out / "REPORT.md").read_text()
    assert "## Table II: evaluation with 3, 4 and 5 robots" in report
    assert "## Table II at 2,048 agent steps (secondary)" in report
    # the same sweep again: nothing to train or evaluate, the checkpoint still there
    assert main([*argv, "--cpus", "1", "--out", str(out), "--plan"]) == 0
    assert (out / "runs" / "open_local_seed0" / "checkpoints" / "ckpt_000000002048.pt").is_file()
