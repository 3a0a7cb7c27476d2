"""Where run folders may be. The command line trusts its user: `train --run-dir`,
`eval --run` and `export-onnx --run` take any path as typed (a bare name is a folder
under runs/, as before). The dashboard's input comes from a browser: a run name stays
one folder under its runs folder, and it loads only checkpoints of its own runs."""

import shutil
from pathlib import Path

import pytest

from ism_lab.cli import main
from ism_lab.config import load_experiment
from ism_lab.errors import UserError
from ism_lab.rl.runs import RunDir
from tests.dashboard_helpers import write_tiny_experiment

TINY = [
    "--robots",
    "2",
    "--mode",
    "shared",
    "--set",
    "world.episode_length=100",
    "--set",
    "ppo.n_envs=2",
    "--set",
    "ppo.time_horizon=32",
    "--set",
    "ppo.batch_size=128",
    "--set",
    "ppo.summary_freq=128",
    "--set",
    "ppo.checkpoint_interval=128",
]


@pytest.fixture
def cwd(tmp_path, monkeypatch):
    """A working directory with a sibling folder, so `../` paths stay in tmp_path."""
    work = tmp_path / "work"
    work.mkdir()
    monkeypatch.chdir(work)
    return work


@pytest.mark.parametrize("where", ["absolute", "../runs/a"])
def test_train_resume_eval_and_export_take_any_path(where, cwd, tmp_path, capsys):
    typed = str(tmp_path / "scratch" / "exp1") if where == "absolute" else where
    folder = (cwd / typed).resolve()
    assert main(["train", "--run-dir", typed, "--steps", "256", "--quiet", *TINY]) == 0
    assert f"run folder {typed}" in capsys.readouterr().out
    assert (folder / "policy.pt").is_file() and (folder / "config.yaml").is_file()
    assert main(["train", "--run-dir", typed, "--resume", "--steps", "384", "--quiet"]) == 0
    assert RunDir.from_cli(typed).read_summary()["steps"] == 384
    assert main(["eval", "--run", typed, "--robots", "2", "--steps", "20", "--envs", "2", "--no-baselines"]) == 0
    assert main(["export-onnx", "--run", typed]) == 0
    assert (folder / "policy.onnx").is_file()
    assert not (cwd / "runs").exists()  # nothing went to the default place


def test_a_bare_name_is_still_a_folder_under_runs(cwd):
    assert RunDir.from_cli("exp2").path == Path("runs/exp2")
    assert RunDir.from_cli("runs/exp2").path == Path("runs/exp2")
    assert RunDir.from_cli("./exp2").path == Path("exp2")
    for nothing in ("", "  ", "/"):
        with pytest.raises(UserError, match="is not a run folder"):
            RunDir.from_cli(nothing)


def test_the_dashboards_run_names_stay_in_its_runs_folder(tmp_path):
    from ism_lab.dashboard.training_session import TrainingSession

    for bad in ("../x", "a/b", "/abs", ".."):
        with pytest.raises(UserError, match="invalid run name"):
            RunDir(bad, root=tmp_path / "runs")
    session = TrainingSession(load_experiment(write_tiny_experiment(tmp_path)), tmp_path / "runs")
    try:
        session.update()
        own = session.save_checkpoint()
        assert own.parent.parent.parent == tmp_path / "runs"
        # the same checkpoint copied out of the runs folder, and a path that climbs out of it
        outside = tmp_path / "elsewhere" / own.parent.parent.name / "checkpoints" / own.name
        outside.parent.mkdir(parents=True)
        shutil.copy(own, outside)
        climbing = tmp_path / "runs" / ".." / "elsewhere" / own.parent.parent.name / "checkpoints" / own.name
        for path in (outside, climbing, tmp_path / "runs" / own.name):
            with pytest.raises(UserError, match="not a checkpoint of a run in"):
                session.load_checkpoint(path)
        assert session.run.path == own.parent.parent  # nothing changed
        assert session.load_checkpoint(own).path == own.parent.parent
    finally:
        session.close("stopped")
