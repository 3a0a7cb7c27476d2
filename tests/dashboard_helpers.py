"""Shared by the dashboard tests: a tiny experiment (updates of 512 agent steps, a
small network, short episodes) so real trainer processes produce metrics, weights and
checkpoints in seconds, and a dashboard config pointing at it with runs in a
temporary folder."""

from __future__ import annotations

from pathlib import Path

import yaml

from ism_lab.bench.headless_browser import free_port, wait_for  # noqa: F401 - shared by the dashboard tests

TINY_PPO = {"buffer_size": 512, "batch_size": 256, "time_horizon": 32, "n_envs": 4, "num_epoch": 1,
            "summary_freq": 512, "checkpoint_interval": 10_000_000, "hidden_units": 32, "num_layers": 1,
            "torch_threads": 1}


def write_tiny_experiment(folder: Path) -> Path:
    path = Path(folder) / "tiny_experiment.yaml"
    # Short episodes (200 decisions, not 1000) so robot-episodes end, and average
    # rewards appear, within seconds.
    path.write_text(yaml.safe_dump({"name": "dashboard-test", "layout": "open", "mode": "shared", "seed": 0,
                                    "world": {"episode_length": 200}, "ism": {}, "ppo": TINY_PPO}))
    return path


def dashboard_config(folder: Path, **overrides):
    from ism_lab.dashboard.settings import DashboardConfig

    data = {"experiment": str(write_tiny_experiment(folder)), "runs_dir": str(Path(folder) / "runs"),
            "weights_every_s": 0.5, "target_steps": 10_000_000}
    data.update(overrides)
    return DashboardConfig(**data)
