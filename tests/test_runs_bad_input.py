"""Bad input to train / eval / export-onnx: one clear message on stderr, exit code 2, no
traceback, and nothing in an existing run folder changed."""

import hashlib
from pathlib import Path

import pytest
import yaml

from ism_lab.cli import main
from ism_lab.config import load_experiment
from ism_lab.rl.ppo import train
from ism_lab.rl.runs import RunDir

TINY = {
    "world.n_robots": 2,
    "mode": "shared",
    "world.episode_length": 100,
    "ppo.n_envs": 2,
    "ppo.time_horizon": 32,
    "ppo.batch_size": 128,
    "ppo.summary_freq": 128,
    "ppo.checkpoint_interval": 128,
    "ppo.max_steps": 512,
}


@pytest.fixture(scope="module")
def trained(tmp_path_factory):
    """One small stopped (resumable) run, copied fresh into each test's folder."""
    root = tmp_path_factory.mktemp("base")
    cfg = load_experiment(None, overrides=TINY)
    run = RunDir("base", root=root / "runs")
    run.create(cfg.model_dump(mode="json"))
    train(cfg, run, progress=False, stop_at=256)
    return run.path


@pytest.fixture
def run_copy(trained, tmp_path, monkeypatch):
    import shutil

    monkeypatch.chdir(tmp_path)
    shutil.copytree(trained, tmp_path / "runs" / "r")
    return tmp_path / "runs" / "r"


def fingerprint(folder: Path) -> dict:
    return {
        str(p.relative_to(folder)): (hashlib.sha256(p.read_bytes()).hexdigest(), p.stat().st_mtime_ns)
        for p in sorted(folder.rglob("*"))
        if p.is_file()
    }


def fails_cleanly(capsys, argv, *needles):
    rc = main(argv)
    err = capsys.readouterr().err
    assert rc == 2, err
    assert "Traceback" not in err
    assert err.startswith(f"ism-lab {argv[0]}: error: "), err
    for needle in needles:
        assert needle in err, err
    return err


def test_resume_of_a_missing_run(capsys, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    fails_cleanly(capsys, ["train", "--run-dir", "runs/nothing", "--resume"], "no run at runs/nothing")
    assert not (tmp_path / "runs" / "nothing").exists()


def test_resume_of_a_corrupt_checkpoint(capsys, run_copy):
    last = sorted((run_copy / "checkpoints").glob("*.pt"))[-1]
    last.write_bytes(last.read_bytes()[:1000])  # truncated, as after a full disk
    before = fingerprint(run_copy)
    fails_cleanly(capsys, ["train", "--run-dir", "runs/r", "--resume"], "corrupt", last.name)
    assert fingerprint(run_copy) == before


def test_resume_of_a_checkpoint_that_is_not_ours(capsys, run_copy):
    import torch

    last = sorted((run_copy / "checkpoints").glob("*.pt"))[-1]
    torch.save({"weights": torch.zeros(3)}, last)
    before = fingerprint(run_copy)
    fails_cleanly(capsys, ["train", "--run-dir", "runs/r", "--resume"], "not an ism-lab PPO checkpoint")
    assert fingerprint(run_copy) == before


def test_resume_of_a_run_with_a_corrupt_config(capsys, run_copy):
    (run_copy / "config.yaml").write_text("mode: [unclosed\n")
    before = fingerprint(run_copy)
    fails_cleanly(capsys, ["train", "--run-dir", "runs/r", "--resume"], "config.yaml")
    assert fingerprint(run_copy) == before


def test_resume_with_an_observation_size_that_does_not_match(capsys, run_copy):
    # the run's config now says local (508 inputs) while its checkpoint has 808
    cfg_path = run_copy / "config.yaml"
    data = yaml.safe_load(cfg_path.read_text())
    data["mode"] = "local"
    cfg_path.write_text(yaml.safe_dump(data, sort_keys=False))
    before = fingerprint(run_copy)
    fails_cleanly(capsys, ["train", "--run-dir", "runs/r", "--resume"], "observations of size 808", "508")
    assert fingerprint(run_copy) == before


def test_resume_refuses_to_change_the_problem(capsys, run_copy):
    before = fingerprint(run_copy)
    fails_cleanly(capsys, ["train", "--run-dir", "runs/r", "--resume", "--robots", "3"], "--robots 3")
    fails_cleanly(capsys, ["train", "--run-dir", "runs/r", "--resume", "--mode", "local"], "--mode local")
    assert fingerprint(run_copy) == before


def test_a_new_run_never_overwrites_an_existing_one(capsys, run_copy):
    before = fingerprint(run_copy)
    fails_cleanly(capsys, ["train", "--run-dir", "runs/r", "--steps", "256"], "already exists", "--resume")
    assert fingerprint(run_copy) == before


@pytest.mark.parametrize(
    "argv,needle",
    [
        (["--mode", "telepathy"], "unknown mode 'telepathy'"),
        (["--layout", "no_such_layout"], "unknown layout 'no_such_layout'"),
        (["--layout", "missing/file.yaml"], "layout file not found"),
        (["--robots", "0"], "--robots must be at least 1"),
        (["--device", "tpu"], "unknown device 'tpu'"),
        (["--set", "ppo.batch_size=99999"], "batch_size"),
        (["--set", "ppo.no_such_key=1"], "no_such_key"),
    ],
)
def test_bad_train_arguments(capsys, tmp_path, monkeypatch, argv, needle):
    monkeypatch.chdir(tmp_path)
    fails_cleanly(capsys, ["train", "--steps", "256", "--quiet", *argv], needle)
    assert not (tmp_path / "runs").exists() or not any((tmp_path / "runs").iterdir())


def test_eval_and_export_of_a_missing_or_corrupt_run(capsys, run_copy):
    fails_cleanly(capsys, ["eval", "--run", "runs/none"], "no run at runs/none")
    fails_cleanly(capsys, ["export-onnx", "--run", "runs/none"], "no run at runs/none")
    fails_cleanly(capsys, ["eval", "--run", "../r"], "no run at ../r")
    fails_cleanly(capsys, ["eval", "--run", "runs/r", "--layout", "atlantis", "--steps", "10"], "unknown layout")
    for ckpt in (run_copy / "checkpoints").glob("*.pt"):
        ckpt.write_bytes(b"not a checkpoint")
    fails_cleanly(capsys, ["eval", "--run", "runs/r", "--steps", "10"], "corrupt")
    fails_cleanly(capsys, ["export-onnx", "--run", "runs/r"], "corrupt")
    assert not (run_copy / "policy.onnx").exists()


@pytest.mark.skipif(__import__("torch").cuda.is_available(), reason="this machine has CUDA")
def test_cuda_asked_for_where_there_is_none(capsys, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    fails_cleanly(
        capsys, ["train", "--steps", "256", "--quiet", "--device", "cuda", "--run-dir", "c"], "no CUDA device"
    )
    assert not (tmp_path / "runs" / "c").exists()


def test_random_bytes_as_a_checkpoint(capsys, run_copy):
    import os

    last = sorted((run_copy / "checkpoints").glob("*.pt"))[-1]
    last.write_bytes(os.urandom(4096))
    before = fingerprint(run_copy)
    fails_cleanly(capsys, ["train", "--run-dir", "runs/r", "--resume"], last.name)
    fails_cleanly(capsys, ["eval", "--run", "runs/r", "--robots", "2", "--steps", "10"])
    assert fingerprint(run_copy) == before


class _Boom:
    """A pickle that would run code when loaded: torch.load(weights_only=True) refuses it."""

    def __reduce__(self):
        return (Path("/tmp/ism_lab_pwned").touch, ())


def test_a_checkpoint_that_runs_code_is_refused_without_running_it(capsys, run_copy):
    import torch

    marker = Path("/tmp/ism_lab_pwned")
    marker.unlink(missing_ok=True)
    last = sorted((run_copy / "checkpoints").glob("*.pt"))[-1]
    torch.save({"model": _Boom()}, last)
    fails_cleanly(capsys, ["train", "--run-dir", "runs/r", "--resume"], last.name)
    assert not marker.exists()
