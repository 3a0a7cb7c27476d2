"""`ppo.pipeline: async` on real runs of a tiny configuration: a seed gives the same
metrics every time, the policy lag is in metrics.csv, and nothing is lost or left behind
however the run ends (Ctrl+C, SIGTERM, TERM then KILL, kill -9)."""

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

from ism_lab.cli import main
from ism_lab.config import load_experiment
from ism_lab.rl.ppo import train
from ism_lab.rl.runs import RunDir
from tests.process_helpers import alive, collector_pids, wait_gone

REPO = Path(__file__).resolve().parent.parent
INTERVAL = 1024  # checkpoint every 4 updates of 256 agent steps
TINY = {
    "world.n_robots": 2,
    "mode": "local",
    "world.episode_length": 100,
    "ppo.n_envs": 4,
    "ppo.time_horizon": 32,
    "ppo.batch_size": 128,
    "ppo.summary_freq": 512,
    "ppo.num_epoch": 1,
    "ppo.hidden_units": 32,
    "ppo.checkpoint_interval": INTERVAL,
    "ppo.pipeline": "async",
}
ARGS = ["--robots", "2", "--mode", "local", "--quiet"] + [
    a for k, v in TINY.items() if k.startswith(("ppo.", "world.")) for a in ("--set", f"{k}={v}")
]


def rows_without_time(run: RunDir) -> list[dict]:
    return [{k: v for k, v in r.items() if k not in ("wall_time", "steps_per_s")} for r in run.read_metrics()]


def start(tmp_path: Path, *extra: str, **kw) -> subprocess.Popen:
    env = {**os.environ, "PYTHONPATH": f"{REPO}{os.pathsep}{os.environ.get('PYTHONPATH', '')}"}
    return subprocess.Popen(
        [sys.executable, "-m", "ism_lab", "train", "--run-dir", "runs/a", *ARGS, *extra],
        cwd=tmp_path,
        env=env,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        **kw,
    )


def wait_for_rows(proc: subprocess.Popen, run: Path, rows: int, timeout: float = 90.0) -> None:
    metrics = run / "metrics.csv"
    end = time.time() + timeout
    while not (metrics.is_file() and len(metrics.read_text().splitlines()) > rows):
        assert proc.poll() is None, proc.communicate()
        assert time.time() < end, "no metrics in time"
        time.sleep(0.1)


def test_a_seed_gives_the_same_async_run_and_the_lag_is_recorded(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    runs = []
    for name in ("one", "two"):
        cfg = load_experiment(None, overrides={**TINY, "ppo.max_steps": 2048})
        run = RunDir(name)
        run.create(cfg.model_dump(mode="json"))
        assert train(cfg, run, progress=False)["pipeline"] == "async"
        runs.append(run)
        (pid,) = collector_pids(run.path)
        assert wait_gone(pid, 5.0)  # the collector ends with the run
    rows = rows_without_time(runs[0])
    np.testing.assert_equal(rows, rows_without_time(runs[1]))  # NaN (no episode ended) equals NaN
    assert len(rows) == 4
    # the first buffer is collected with the first weights, every later one a step behind
    assert [r["policy_lag"] for r in rows] == [0.5, 1.0, 1.0, 1.0]
    # and the run differs from sync (where every buffer is collected with the current weights)
    cfg = load_experiment(None, overrides={**TINY, "ppo.max_steps": 2048, "ppo.pipeline": "sync"})
    run = RunDir("sync")
    run.create(cfg.model_dump(mode="json"))
    train(cfg, run, progress=False)
    sync_rows = rows_without_time(run)
    assert [r["policy_lag"] for r in sync_rows] == [0.0] * 4
    assert [r["value_loss"] for r in sync_rows][1:] != [r["value_loss"] for r in rows][1:]


@pytest.mark.parametrize("how", ["SIGTERM", "Ctrl+C in the terminal"])
def test_sigterm_and_ctrl_c_save_a_checkpoint_and_resume_goes_on(tmp_path, monkeypatch, how):
    run = tmp_path / "runs" / "a"
    # a terminal's Ctrl+C reaches the whole foreground process group, the collector too
    proc = start(tmp_path, "--steps", "10000000", start_new_session=how != "SIGTERM")
    wait_for_rows(proc, run, 2)
    (collector,) = collector_pids(run)
    if how == "SIGTERM":
        proc.send_signal(signal.SIGTERM)
    else:
        os.killpg(proc.pid, signal.SIGINT)
    out, err = proc.communicate(timeout=60)
    assert proc.returncode == 130, err
    assert "Traceback" not in err and "interrupted" in err
    said = f"interrupted ({'SIGTERM' if how == 'SIGTERM' else 'SIGINT'}); saving a checkpoint"
    assert said in (run / "train.log").read_text()
    assert wait_gone(collector, 5.0)

    summary = json.loads((run / "summary.json").read_text())
    assert summary["status"] == "interrupted"
    ckpt = sorted((run / "checkpoints").glob("ckpt_*.pt"))[-1]
    state = torch.load(ckpt, weights_only=True)
    assert state["steps"] == summary["steps"] == RunDir("a", root=run.parent).read_metrics()[-1]["steps"]

    # --resume goes on from there (the buffer that was in flight is collected again)
    monkeypatch.chdir(tmp_path)
    target = summary["steps"] + 512
    assert main(["train", "--run-dir", "runs/a", "--resume", "--steps", str(target), "--quiet"]) == 0
    assert json.loads((run / "summary.json").read_text())["steps"] == target
    assert f"resumed from {ckpt.name} at {summary['steps']} steps" in (run / "train.log").read_text()
    assert not any(alive(pid) for pid in collector_pids(run))


@pytest.mark.parametrize("how", ["kill -9", "TERM then KILL"])
def test_no_collector_outlives_a_killed_run_and_at_most_one_interval_is_lost(tmp_path, how):
    run = tmp_path / "runs" / "a"
    proc = start(tmp_path, "--steps", "10000000")
    end = time.time() + 90
    while len(list((run / "checkpoints").glob("ckpt_*.pt"))) < 1:
        assert proc.poll() is None and time.time() < end, proc.communicate()
        time.sleep(0.1)
    wait_for_rows(proc, run, 3)
    (collector,) = collector_pids(run)
    if how == "TERM then KILL":
        proc.send_signal(signal.SIGTERM)  # mid-way through its clean stop, if it got that far
        time.sleep(0.05)
    proc.kill()
    proc.wait(timeout=30)
    assert wait_gone(collector, 5.0), f"the collector {collector} outlived its trainer"

    last_ckpt = max(
        int(torch.load(p, weights_only=True)["counters"]["steps"]) for p in (run / "checkpoints").glob("ckpt_*.pt")
    )
    done = max(r["steps"] for r in RunDir("a", root=run.parent).read_metrics())
    assert done - last_ckpt <= INTERVAL + 512  # one interval (+ one window of rounding)


def test_live_changes_reach_the_collectors_worlds_between_two_updates(tmp_path):
    """The dashboard's network, occlusion, team and layout changes (`Trainer.reconfigure`)
    land in the collector process's worlds before the next update's buffer; a refused
    one changes nothing there either."""
    from ism_lab.config import CommConfig
    from ism_lab.dashboard.training_session import TrainingSession
    from ism_lab.errors import UserError
    from tests.dashboard_helpers import write_tiny_experiment

    cfg = load_experiment(write_tiny_experiment(tmp_path), overrides={"ppo.pipeline": "async"})
    session = TrainingSession(cfg, tmp_path / "runs")
    pipeline = session.trainer.pipeline
    try:
        session.update()
        assert pipeline.worlds() == {
            "n_envs": 4,
            "n_robots": 4,
            "layout": "open",
            "occlusion": False,
            "comm": CommConfig().model_dump(mode="json"),
            "clock": 2 * cfg.ppo.time_horizon,  # the buffer learned from and the one in flight
        }
        lossy = {"drop": 0.4, "delay": 3, "offline": [2], "broadcast_drop": 0.1, "max_age": 50}
        session.configure(comm=lossy, occlusion=True)
        seen = pipeline.worlds()
        assert CommConfig(**seen["comm"]) == CommConfig(**lossy) and seen["occlusion"]
        assert session.env.comm == CommConfig(**lossy)  # and what the dashboard shows follows
        with pytest.raises(UserError, match="robot 7"):
            session.configure(comm={**lossy, "offline": [7]})
        assert pipeline.worlds() == seen
        session.update()

        session.configure(team_size=2, layout="office", comm={**lossy, "offline": [1]})
        assert pipeline.worlds()["n_robots"] == 2 and pipeline.worlds()["layout"] == "office"
        steps = session.counters.steps
        session.update()
        assert session.counters.steps == steps + 4 * 2 * 32  # the next buffer is the new team's
        assert session.trainer.window_lags[-1] == 0  # collected after the change, with the newest weights
    finally:
        session.close("stopped")
    assert wait_gone(pipeline.collector_pid, 5.0)
