"""Run folders: contents, TensorBoard tags, checkpoints, resume and Ctrl+C, on real
training runs of a tiny configuration."""

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import torch
import yaml

from ism_lab.cli import main
from ism_lab.config import ExperimentConfig, load_experiment
from ism_lab.errors import UserError
from ism_lab.rl.ppo import train
from ism_lab.rl.update import decayed
from ism_lab.rl.runs import METRIC_COLUMNS, RunDir, check_run_name

REPO = Path(__file__).resolve().parent.parent
TINY = {
    "world.n_robots": 2,
    "mode": "local",
    "world.episode_length": 100,
    "ppo.n_envs": 4,
    "ppo.time_horizon": 32,
    "ppo.batch_size": 128,
    "ppo.summary_freq": 512,
    "ppo.checkpoint_interval": 512,
}
TINY_ARGS = ["--robots", "2", "--mode", "local", "--quiet"] + [
    a for k, v in TINY.items() if k.startswith(("ppo.", "world.")) for a in ("--set", f"{k}={v}")
]


@pytest.fixture
def in_tmp(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    return tmp_path


def new_run(name, **extra):
    cfg = load_experiment(None, overrides={**TINY, **extra})
    run = RunDir(name)
    run.create(cfg.model_dump(mode="json"))
    return cfg, run


def rows_without_time(run):
    return [{k: v for k, v in r.items() if k not in ("wall_time", "steps_per_s")} for r in run.read_metrics()]


def test_run_names_cannot_escape_runs():
    assert check_run_name("runs/open_shared") == "open_shared"
    assert check_run_name("a.b-c_1") == "a.b-c_1"
    for bad in ("../x", "runs/../x", "a/b", "/abs", "..", "", "x/..", "a\\b", "-lead"):
        with pytest.raises(UserError):
            check_run_name(bad)


def test_run_folder_contents_and_tensorboard_tags(in_tmp):
    cfg, run = new_run("full", **{"ppo.max_steps": 1536})
    result = train(cfg, run, progress=False)
    p = run.path
    assert {"config.yaml", "metrics.csv", "metrics.jsonl", "policy.pt", "summary.json", "checkpoints", "train.log"} - {
        x.name for x in p.iterdir()
    } <= {"train.log"}
    assert not list(p.rglob("*.tmp")), "atomic writes leave no temp files"
    # the resolved config reads back as the same experiment
    assert ExperimentConfig.model_validate(yaml.safe_load((p / "config.yaml").read_text())) == cfg
    header = (p / "metrics.csv").read_text().splitlines()[0].split(",")
    assert header == METRIC_COLUMNS
    rows = run.read_metrics()
    assert [r["steps"] for r in rows] == [512, 1024, 1536]
    assert len((p / "metrics.jsonl").read_text().splitlines()) == 3
    summary = json.loads((p / "summary.json").read_text())
    assert summary["status"] == "completed" and summary["steps"] == 1536 == result["steps"]
    assert summary["obs_dim"] == 508 and summary["mode"] == "local"

    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

    acc = EventAccumulator(str(p))
    acc.Reload()
    tags = set(acc.Tags()["scalars"])
    assert {
        "Environment/Cumulative Reward",
        "Environment/Episode Length",
        "Policy/Entropy",
        "Policy/Learning Rate",
        "Losses/Policy Loss",
        "Losses/Value Loss",
    } <= tags
    assert [e.step for e in acc.Scalars("Policy/Learning Rate")] == [512, 1024, 1536]


def test_checkpoints_keep_the_last_few_and_load_without_code(in_tmp):
    cfg, run = new_run("ck", **{"ppo.max_steps": 1024, "ppo.checkpoint_interval": 256, "ppo.keep_checkpoints": 2})
    train(cfg, run, progress=False)
    names = [c.name for c in run.checkpoints()]  # 4 were written, the newest 2 kept
    assert names == ["ckpt_000000000768.pt", "ckpt_000000001024.pt"]
    state = torch.load(run.checkpoints()[-1], weights_only=True)
    assert state["steps"] == 1024 and state["spec"]["obs_dim"] == 508
    assert set(state["rng"]) >= {"torch", "numpy"}
    policy = torch.load(run.policy_path, weights_only=True)
    assert policy["model"].keys() == state["model"].keys()


def test_resume_continues_counters_optimiser_and_schedule(in_tmp):
    # 4 updates of 256 agent steps, a metrics row after each; stopped after the second
    cfg, run = new_run("r", **{"ppo.max_steps": 1024, "ppo.summary_freq": 256})
    stopped = train(cfg, run, progress=False, stop_at=512)
    assert stopped["status"] == "stopped" and stopped["steps"] == 512
    assert not run.policy_path.exists()
    first_rows = rows_without_time(run)

    # resuming twice from the same checkpoint gives the same run (the worlds are re-seeded
    # from the seed and the step count)
    import shutil

    shutil.copytree(run.path, Path("runs/r_copy"))
    assert main(["train", "--run-dir", "runs/r", "--resume", "--quiet"]) == 0
    assert main(["train", "--run-dir", "r_copy", "--resume", "--quiet"]) == 0
    copy = RunDir("r_copy")
    np.testing.assert_equal(rows_without_time(run), rows_without_time(copy))

    summary = json.loads(run.summary_path.read_text())
    assert summary["status"] == "completed" and summary["steps"] == 1024
    rows = run.read_metrics()
    steps = [r["steps"] for r in rows]
    assert steps == [256, 512, 768, 1024]
    np.testing.assert_equal(rows_without_time(run)[:2], first_rows)  # the stopped part is kept as is
    # the learning-rate schedule picked up from the step count, not from zero
    assert rows[2]["learning_rate"] == pytest.approx(decayed("linear", 3e-4, 1e-10, 512, 1024))
    # Adam's step count spans both parts: 4 updates x 3 epochs x 2 minibatches
    state = torch.load(run.checkpoints()[-1], weights_only=True)
    assert int(state["optimizer"]["state"][0]["step"]) == 4 * 3 * 2
    assert state["counters"]["updates"] == 4
    assert "resumed from ckpt_000000000512.pt at 512 steps" in (run.path / "train.log").read_text()
    # extending a finished run with --steps
    assert main(["train", "--run-dir", "runs/r", "--resume", "--steps", "1280", "--quiet"]) == 0
    assert run.read_metrics()[-1]["steps"] == 1280
    assert yaml.safe_load(run.config_path.read_text())["ppo"]["max_steps"] == 1280


def test_ctrl_c_saves_a_checkpoint_and_the_metrics(in_tmp):
    env = {**os.environ, "PYTHONPATH": f"{REPO}{os.pathsep}{os.environ.get('PYTHONPATH', '')}"}
    cmd = [sys.executable, "-m", "ism_lab", "train", "--run-dir", "runs/ctrlc", "--steps", "10000000", *TINY_ARGS]
    proc = subprocess.Popen(cmd, cwd=in_tmp, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    metrics = in_tmp / "runs" / "ctrlc" / "metrics.csv"
    deadline = time.time() + 90
    while time.time() < deadline and (not metrics.is_file() or len(metrics.read_text().splitlines()) < 4):
        assert proc.poll() is None, proc.communicate()
        time.sleep(0.2)
    proc.send_signal(signal.SIGINT)
    out, err = proc.communicate(timeout=60)
    assert proc.returncode == 130, err
    assert "Traceback" not in err and "interrupted" in err

    run = RunDir("ctrlc")
    summary = json.loads(run.summary_path.read_text())
    assert summary["status"] == "interrupted"
    state = torch.load(run.checkpoints()[-1], weights_only=True)
    assert state["steps"] == summary["steps"] == run.read_metrics()[-1]["steps"]
    assert all(torch.isfinite(t).all() for t in state["model"].values())
    # and it resumes from there
    target = summary["steps"] + 512
    assert main(["train", "--run-dir", "runs/ctrlc", "--resume", "--steps", str(target), "--quiet"]) == 0
    assert json.loads(run.summary_path.read_text())["steps"] == target


def test_a_ctrl_c_that_lands_in_a_finalizer_still_stops_training():
    # Python swallows a KeyboardInterrupt raised inside __del__ ("Exception ignored"), so
    # training holds Ctrl+C as a flag and raises it itself at its next check
    from ism_lab.rl.ctrl_c import CtrlC

    class SignalsWhileCollected:
        def __del__(self):
            os.kill(os.getpid(), signal.SIGINT)
            time.sleep(0.05)  # the handler runs here, inside the finalizer

    ctrl_c = CtrlC().install()
    try:
        SignalsWhileCollected()
        assert ctrl_c.pressed
        with pytest.raises(KeyboardInterrupt):
            ctrl_c.check()
    finally:
        ctrl_c.uninstall()
    assert signal.getsignal(signal.SIGINT) is signal.default_int_handler
