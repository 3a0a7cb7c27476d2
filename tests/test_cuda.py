"""`--device cuda` end to end (issue 27, point 5): the update on the GPU, acting on the CPU
next to the worlds with a twin of the network whose weights are handed over once per
update, and what the run leaves (metrics, checkpoint, policy) readable on a machine
without a GPU. Runs only where torch sees CUDA."""

import math

import pytest
import torch

from ism_lab.config import load_experiment
from ism_lab.rl.networks import network_from_spec
from ism_lab.rl.runs import RunDir
from ism_lab.rl.trainer import Trainer

pytestmark = pytest.mark.skipif(not torch.cuda.is_available(), reason="no CUDA device here")

SMALL = {
    "seed": 1,
    "world.episode_length": 40,
    "ppo.n_envs": 4,
    "ppo.time_horizon": 32,
    "ppo.buffer_size": 512,
    "ppo.batch_size": 128,
    "ppo.max_steps": 1536,
    "ppo.summary_freq": 512,
    "ppo.torch_threads": 1,
}


def train(tmp_path, name, **overrides):
    cfg = load_experiment(None, overrides={**SMALL, **overrides})
    run = RunDir(name, root=tmp_path)
    run.create(cfg.model_dump(mode="json"))
    trainer = Trainer(cfg, run, device="cuda")
    handed_over = []
    while not trainer.completed:
        trainer.update()
        # the twin acts with what the learner had when this buffer was collected: after
        # the next collect it holds the learner's weights of now
        trainer.collector.sync_weights()
        handed_over.append(
            all(
                torch.equal(a, b.cpu())
                for a, b in zip(trainer.collector.act_net.state_dict().values(), trainer.net.state_dict().values())
            )
        )
    assert next(trainer.net.parameters()).device.type == "cuda"
    assert next(trainer.collector.act_net.parameters()).device.type == "cpu"
    assert trainer.buf.obs.device.type == "cuda"
    trainer.close("completed")
    return run, handed_over


@pytest.mark.parametrize("overrides", [{"mode": "shared"}, {"mode": "commnet", "ppo.encoder": "mlp"}])
def test_training_on_the_gpu_acts_on_the_cpu_and_leaves_a_policy_any_machine_reads(tmp_path, overrides):
    run, handed_over = train(tmp_path, "a", **overrides)
    assert all(handed_over)
    rows = run.read_metrics()
    assert len(rows) == 3 and all(math.isfinite(r["policy_loss"]) and math.isfinite(r["value_loss"]) for r in rows)
    assert rows[-1]["episodes"] > 0 and math.isfinite(rows[-1]["avg_reward"])
    policy = torch.load(run.path / "policy.pt", map_location="cpu", weights_only=True)
    net = network_from_spec(policy["spec"])
    net.load_state_dict(policy["model"])  # a machine without a GPU runs it
    with torch.inference_mode():
        logits, _ = net(torch.zeros(2, net.obs_dim), torch.ones(1, 2, 2, dtype=torch.bool) if net.team else None)
    assert torch.isfinite(logits).all()


def test_the_same_seed_gives_the_same_run_on_the_gpu(tmp_path):
    a, _ = train(tmp_path, "a")
    b, _ = train(tmp_path, "b")
    keys = ("policy_loss", "value_loss", "entropy", "avg_reward")
    assert [[r[k] for k in keys] for r in a.read_metrics()] == [[r[k] for k in keys] for r in b.read_metrics()]
