"""`ppo.encoder: cnn` everywhere a policy is used: train, resume, evaluate, the dashboard's
trainer and live world, and a sweep task (ONNX export: tests/test_onnx_export.py)."""

import numpy as np
import pytest
import torch

from ism_lab.config import ISMConfig, WorldConfig, load_experiment
from ism_lab.env import observation_layout
from ism_lab.errors import UserError
from ism_lab.rl.evaluate import evaluate_run
from ism_lab.ppo_config import PPOConfig
from ism_lab.rl.networks import ActorCritic, GridEncoder, same_network
from ism_lab.rl.ppo import train
from ism_lab.rl.runs import RunDir

TINY = {
    "world.n_robots": 2,
    "mode": "shared",
    "world.episode_length": 100,
    "ppo.n_envs": 4,
    "ppo.time_horizon": 32,
    "ppo.batch_size": 128,
    "ppo.summary_freq": 512,
    "ppo.checkpoint_interval": 512,
    "ppo.encoder": "cnn",
}


@pytest.fixture
def in_tmp(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    return tmp_path


def trained(name, steps, **extra):
    cfg = load_experiment(None, overrides={**TINY, "ppo.max_steps": steps, **extra})
    run = RunDir(name)
    run.create(cfg.model_dump(mode="json"))
    return cfg, run, train(cfg, run, progress=False)


def test_the_cnn_reads_the_grid_and_the_ism_as_images():
    layout = observation_layout(WorldConfig(), ISMConfig(), "shared")
    assert layout == {"grid": [5, 10, 10], "own": 8, "ism": [3, 10, 10]}
    net = ActorCritic.for_env(PPOConfig(encoder="cnn"), layout, [3, 3, 3, 2])
    assert net.obs_dim == 808 and isinstance(net.actor_encoder, GridEncoder)
    convs = [m for m in net.modules() if isinstance(m, torch.nn.Conv2d)]
    assert [c.in_channels for c in convs] == [5, 16, 3, 16]  # grid stack, then ISM stack
    # a package moved by one cell of the local grid changes what the network sees there
    obs = torch.zeros(2, 808)
    obs[0, 2 * 100 + 3 * 10 + 4] = 1.0  # packages channel, cell (3, 4)
    obs[1, 2 * 100 + 3 * 10 + 5] = 1.0  # cell (3, 5)
    features = net.actor_encoder(obs)
    assert features.shape == (2, 64 + 8 + 64) and not torch.allclose(features[0], features[1])
    local = ActorCritic.for_env(
        PPOConfig(encoder="cnn"), observation_layout(WorldConfig(), ISMConfig(), "local"), [3, 3, 3, 2]
    )
    assert local.obs_dim == 508 and local.actor_encoder.ism is None
    assert ActorCritic.from_spec(net.spec()).spec() == net.spec()


def test_a_checkpoint_from_before_encoders_still_loads_as_an_mlp():
    old = {"obs_dim": 808, "nvec": [3, 3, 3, 2], "hidden_units": 128, "num_layers": 2, "shared_trunk": True}
    net = ActorCritic.from_spec(old)
    assert net.encoder_name == "mlp" and same_network(old, net.spec())
    assert not same_network(
        old,
        ActorCritic.for_env(
            PPOConfig(encoder="cnn"), observation_layout(WorldConfig(), ISMConfig(), "shared"), [3, 3, 3, 2]
        ).spec(),
    )
    assert "actor_body.0.weight" in net.state_dict()  # the old parameter names


def test_cnn_trains_resumes_and_refuses_another_encoder(in_tmp):
    cfg, run, first = trained("cnn", 512)
    assert first["status"] == "completed" and first["steps"] == 512
    record = run.load_policy()
    assert record["spec"]["encoder"] == "cnn" and record["spec"]["layout"]["ism"] == [3, 10, 10]
    longer = cfg.model_copy(update={"ppo": cfg.ppo.model_copy(update={"max_steps": 1024})})
    again = train(longer, run, resume=True, progress=False, config_to_write=longer.model_dump(mode="json"))
    assert again["status"] == "completed" and again["steps"] == 1024
    mlp = cfg.model_copy(update={"ppo": cfg.ppo.model_copy(update={"encoder": "mlp", "max_steps": 2048})})
    with pytest.raises(UserError, match="does not match"):
        train(mlp, run, resume=True, progress=False)


def test_cnn_policy_evaluates(in_tmp):
    trained("cnn_eval", 512)
    rows = list(evaluate_run("cnn_eval", robots=(2, 3), steps=100, n_envs=2, baselines=()))
    assert {r["n_robots"] for r in rows} == {2, 3} and all(np.isfinite(r["team_score"]) for r in rows)


def test_the_dashboard_trains_and_shows_a_cnn_policy(tmp_path):
    from ism_lab.dashboard.live_world import LiveWorld
    from ism_lab.dashboard.training_session import TrainingSession

    cfg = load_experiment(None, overrides={**TINY, "ppo.max_steps": 10_000})
    session = TrainingSession(cfg, tmp_path / "runs")
    session.update()
    assert session.trainer.net.spec()["encoder"] == "cnn" and session.counters.steps > 0
    live = LiveWorld(cfg, layout="open", mode="shared", n_robots=3, seed=0)
    live.load_weights("shared", session.trainer.net.spec(), session.trainer.net.state_dict(), session.counters.steps)
    live.step(3)
    assert live.decisions == 3 and live.nets["shared"].encoder_name == "cnn"
    session.close("stopped")


def test_a_sweep_task_trains_and_evaluates_a_cnn(tmp_path):
    from ism_lab.sweep.trial import run_task

    cfg = load_experiment(None, overrides={**TINY, "ppo.max_steps": 512, "layout": "office"})
    task = {
        "kind": "trial",
        "name": "office_shared_seed0",
        "config": cfg.model_dump(mode="json"),
        "train": "fresh",
        "files": {},
        "threads": 1,
        "eval": {"robots": [3], "steps": 100, "n_envs": 2, "seed": 7, "sampled": False, "baselines": []},
    }
    events = list(run_task(task))
    assert events[-1]["event"] == "finished"
    assert "policy.pt" in events[-1]["files"] and "eval.json" in events[-1]["files"]
