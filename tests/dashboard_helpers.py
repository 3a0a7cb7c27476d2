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

    # trainer_nice: a test dashboard's trainer trains on for as long as its module runs,
    # in a session of its own that the kernel weighs as much as the whole test run; on
    # two cores it took a core from the browser and the server the tests wait for
    data = {"experiment": str(write_tiny_experiment(folder)), "runs_dir": str(Path(folder) / "runs"),
            "weights_every_s": 0.5, "target_steps": 10_000_000, "trainer_nice": 5}
    data.update(overrides)
    return DashboardConfig(**data)


def running_dashboard(folder: Path):
    """A started dashboard on a free local port whose ISM-Shared trainer has taken its
    first steps; stopped when the generator is closed (a pytest fixture's yield)."""
    from ism_lab.dashboard.server import Dashboard

    d = Dashboard(dashboard_config(folder), host="127.0.0.1", port=free_port())
    d.start()
    try:
        wait_for(lambda: d.trainers.info["shared"].status.get("steps", 0) > 0, what="the ISM-Shared trainer")
        yield d
    finally:
        d.stop()
