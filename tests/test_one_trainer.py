"""One trainer: the dashboard's trainer process and `ism-lab train` are the same code
(`ism_lab.rl.trainer.Trainer`), so with no live change they write the same numbers, and
`ism-lab train --resume` continues a dashboard checkpoint exactly as it continues its own."""

from __future__ import annotations

import csv
import time
from pathlib import Path

import torch
import yaml

from ism_lab.cli import main
from ism_lab.config import load_experiment
from ism_lab.dashboard.trainer_process import TrainerProcess

TIMING = {"wall_time", "steps_per_s"}  # the only columns that may differ: they are clocks


def _experiment(folder: Path) -> Path:
    path = folder / "experiment.yaml"
    path.write_text(
        yaml.safe_dump(
            {
                "name": "one-trainer",
                "layout": "open",
                "mode": "shared",
                "seed": 3,
                "world": {"n_robots": 2, "episode_length": 100},
                "ppo": {
                    "max_steps": 2048,
                    "buffer_size": 512,
                    "batch_size": 256,
                    "time_horizon": 32,
                    "n_envs": 8,
                    "num_epoch": 2,
                    "summary_freq": 512,
                    "checkpoint_interval": 1024,
                    "hidden_units": 32,
                    "num_layers": 1,
                    "torch_threads": 1,
                },
            }
        )
    )
    return path


def _metrics_text(run: Path) -> list[dict]:
    """metrics.csv as written (strings, so equal means equal to the last digit)."""
    with open(run / "metrics.csv", newline="") as f:
        return [{k: v for k, v in row.items() if k not in TIMING} for row in csv.DictReader(f)]


def _train_in_the_dashboards_process(experiment: Path, runs_root: Path) -> Path:
    """The dashboard's own trainer process, started as `ism-lab serve` starts it, run until
    its run completes; returns the run folder it made."""
    cfg = load_experiment(experiment)
    proc = TrainerProcess(
        cfg.mode,
        {
            "experiment": cfg.model_dump(mode="json"),
            "runs_root": str(runs_root),
            "running": True,
            "threads": 1,
            "weights_every_s": 3600,
        },
    )
    try:
        end, status = time.monotonic() + 180, {}
        while not status.get("completed"):
            assert proc.alive and time.monotonic() < end, f"the trainer did not complete: {status}"
            for kind, msg in proc.poll():
                assert kind != "error", msg
                if kind == "status":
                    status = msg
            time.sleep(0.05)
    finally:
        proc.stop()
    return Path(status["run_path"])


def test_the_dashboards_trainer_and_ism_lab_train_are_one(tmp_path):
    experiment = _experiment(tmp_path)
    dash_run = _train_in_the_dashboards_process(experiment, tmp_path / "dash_runs")
    cli_run = tmp_path / "cli_run"
    assert main(["train", "--config", str(experiment), "--run-dir", str(cli_run), "--quiet"]) == 0

    rows = _metrics_text(cli_run)
    assert [r["steps"] for r in rows] == ["512", "1024", "1536", "2048"]
    assert _metrics_text(dash_run) == rows
    policies = [torch.load(r / "policy.pt", weights_only=True) for r in (cli_run, dash_run)]
    assert policies[0]["model"].keys() == policies[1]["model"].keys()
    assert all(torch.equal(policies[0]["model"][k], policies[1]["model"][k]) for k in policies[0]["model"])
    summaries = [yaml.safe_load((r / "summary.json").read_text()) for r in (cli_run, dash_run)]
    assert [s["source"] for s in summaries] == ["ism-lab train", "ism-lab serve"]
    assert summaries[0]["final_avg_reward"] == summaries[1]["final_avg_reward"]

    # `--resume` goes on from the dashboard's checkpoint as from its own: the same rows
    for run in (cli_run, dash_run):
        assert main(["train", "--run-dir", str(run), "--resume", "--steps", "3072", "--quiet"]) == 0
    resumed = _metrics_text(cli_run)
    assert [r["steps"] for r in resumed] == ["512", "1024", "1536", "2048", "2560", "3072"]
    assert _metrics_text(dash_run) == resumed
