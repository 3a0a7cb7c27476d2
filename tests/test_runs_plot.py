"""The training-curve helper on a real run's metrics.csv."""

from ism_lab.config import load_experiment
from ism_lab.report.training_curve import plot_training_curve
from ism_lab.rl.ppo import train
from ism_lab.rl.runs import RunDir


def test_plot_training_curve(tmp_path):
    cfg = load_experiment(
        None,
        overrides={
            "world.n_robots": 2,
            "mode": "local",
            "world.episode_length": 50,
            "ppo.n_envs": 2,
            "ppo.time_horizon": 32,
            "ppo.batch_size": 128,
            "ppo.summary_freq": 128,
            "ppo.max_steps": 640,
        },
    )
    run = RunDir("plot", root=tmp_path)
    run.create(cfg.model_dump(mode="json"))
    train(cfg, run, progress=False)
    out = plot_training_curve(
        run.metrics_csv, tmp_path / "docs" / "curve.png", baselines={"random": -3.0, "greedy": 5.0}, episode_length=50
    )
    data = out.read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n" and len(data) > 10_000
