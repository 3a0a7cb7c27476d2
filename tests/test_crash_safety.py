"""kill -9 during training, then --resume: at most one checkpoint interval of work is
lost, and what was saved (checkpoints, metrics) stays valid."""

import csv
import os
import signal
import subprocess
import sys
from pathlib import Path

import torch

from tests.dashboard_helpers import wait_for

INTERVAL = 1024  # 4 updates of 256 agent steps
ARGS = [
    "--robots",
    "2",
    "--mode",
    "local",
    "--quiet",
    "--run-dir",
    "runs/crash",
    "--set",
    "world.episode_length=100",
    "--set",
    "ppo.n_envs=4",
    "--set",
    "ppo.time_horizon=32",
    "--set",
    "ppo.batch_size=128",
    "--set",
    "ppo.summary_freq=512",
    "--set",
    f"ppo.checkpoint_interval={INTERVAL}",
    "--set",
    "ppo.keep_checkpoints=3",
]


def train(tmp_path, *extra, **kw):
    return subprocess.Popen(
        [sys.executable, "-m", "ism_lab", "train", *ARGS, *extra],
        cwd=tmp_path,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        **kw,
    )


def metric_steps(run: Path) -> list[float]:
    with open(run / "metrics.csv", newline="") as f:
        return [float(r["steps"]) for r in csv.DictReader(f)]


def checkpoints(run: Path) -> list[Path]:
    return sorted(run.rglob("*.pt"))


def test_kill_9_then_resume_loses_at_most_one_checkpoint_interval(tmp_path):
    run = tmp_path / "runs" / "crash"
    proc = train(tmp_path, "--steps", "10000000")

    def between_two_checkpoints() -> bool:
        """Two checkpoints saved, and the metrics past the newer one: the kill lands
        somewhere between two checkpoints, with work to lose."""
        assert proc.poll() is None, proc.stderr.read()
        saved = [p for p in checkpoints(run) if p.name.startswith("ckpt_")]
        if len(saved) < 2 or not (run / "metrics.csv").is_file():
            return False
        newest = max(int(p.stem.split("_")[1]) for p in saved)
        try:
            return max(metric_steps(run), default=0) > newest
        except (TypeError, ValueError):  # a line being written
            return False

    wait_for(between_two_checkpoints, timeout=120, every=0.05, what="training past its second checkpoint")
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait(timeout=30)

    # What was saved is valid: every checkpoint loads without executing code, the
    # metrics parse (a torn last line is tolerated by the reader below).
    saved = [p for p in checkpoints(run) if p.name.startswith("ckpt_")]
    assert saved
    last_ckpt_steps = 0
    for p in saved:
        state = torch.load(p, map_location="cpu", weights_only=True)
        last_ckpt_steps = max(last_ckpt_steps, int(state["counters"]["steps"]))
    done_before_kill = max(metric_steps(run))
    assert done_before_kill - last_ckpt_steps <= INTERVAL + 512  # one interval (+ one buffer of rounding)

    target = int(done_before_kill) + 1024  # past the kill, a few updates on from the checkpoint
    resumed = train(tmp_path, "--resume", "--steps", str(target))
    out, err = resumed.communicate(timeout=240)
    assert resumed.returncode == 0, err
    steps = metric_steps(run)
    assert steps == sorted(steps) and len(steps) == len(set(steps))  # no window written twice
    assert steps[-1] >= target
    assert (run / "summary.json").is_file()


def test_a_half_written_metrics_line_is_ignored_and_dropped_on_resume(tmp_path, monkeypatch):
    from ism_lab.rl.runs import RunDir

    monkeypatch.chdir(tmp_path)
    run = RunDir("torn")
    run.create({"name": "torn"})
    for step in (512, 1024):
        run.append_metrics({"steps": step, "wall_time": 1.0, "avg_reward": 1.5})
    with open(run.metrics_csv, "a") as f:
        f.write("1536,2.0,1.")  # the process died here
    assert [r["steps"] for r in run.read_metrics()] == [512, 1024]
    run.truncate_metrics(2048)
    assert [r["steps"] for r in run.read_metrics()] == [512, 1024]
    assert run.metrics_csv.read_text().endswith("\n")
