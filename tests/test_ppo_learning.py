"""PPO: the pieces (distribution, GAE, schedules) and the whole trainer on the real
BatchEnv: it learns, it is deterministic, and a NaN never reaches a checkpoint."""

import math

import numpy as np
import pytest
import torch

from ism_lab.config import load_experiment
from ism_lab.env import BatchEnv
from ism_lab.rl.evaluate import rollout_totals
from ism_lab.policies import RandomPolicy
from ism_lab.rl import trainer as trainer_mod
from ism_lab.rl.networks import ActorCritic, MultiCategorical
from ism_lab.rl.ppo import train
from ism_lab.rl.update import compute_gae, decayed, ppo_update
from ism_lab.rl.rollout import Rollout
from ism_lab.rl.runs import RunDir

# A few hundred agent steps per update so trainer tests take a second or two.
TINY = {
    "world.n_robots": 2,
    "mode": "local",
    "world.episode_length": 100,
    "ppo.n_envs": 4,
    "ppo.time_horizon": 32,
    "ppo.batch_size": 128,
    "ppo.summary_freq": 512,
    "ppo.checkpoint_interval": 1024,
}


def make_run(tmp_path, name, overrides):
    cfg = load_experiment(None, overrides=overrides)
    run = RunDir(name, root=tmp_path / "runs")
    run.create(cfg.model_dump(mode="json"))
    return cfg, run


def test_multicategorical_matches_torch_distributions():
    torch.manual_seed(0)
    nvec = [3, 3, 3, 2]
    dist = MultiCategorical(nvec)
    logits = torch.randn(64, sum(nvec)) * 3
    actions = dist.sample(logits)
    assert actions.shape == (64, 4)
    assert (actions < torch.tensor(nvec)).all() and (actions >= 0).all()
    lp, ent = dist.log_prob_entropy(logits, actions)
    parts = torch.split(logits, nvec, dim=1)
    ref = [torch.distributions.Categorical(logits=p) for p in parts]
    ref_lp = sum(c.log_prob(actions[:, i]) for i, c in enumerate(ref))
    ref_ent = sum(c.entropy() for c in ref)
    torch.testing.assert_close(lp, ref_lp)
    torch.testing.assert_close(ent, ref_ent)
    # the mode of each branch
    det = dist.sample(logits, deterministic=True)
    assert torch.equal(det, torch.stack([p.argmax(1) for p in parts], 1))


def test_sampling_follows_the_probabilities():
    torch.manual_seed(1)
    dist = MultiCategorical([3, 2])
    logits = torch.log(torch.tensor([[0.7, 0.2, 0.1, 0.9, 0.1]])).repeat(20000, 1)
    a = dist.sample(logits)
    freq0 = torch.bincount(a[:, 0], minlength=3).float() / len(a)
    freq1 = torch.bincount(a[:, 1], minlength=2).float() / len(a)
    torch.testing.assert_close(freq0, torch.tensor([0.7, 0.2, 0.1]), atol=0.015, rtol=0)
    torch.testing.assert_close(freq1, torch.tensor([0.9, 0.1]), atol=0.015, rtol=0)


def test_gae_matches_a_direct_computation():
    g = torch.Generator().manual_seed(0)
    T, A, gamma, lam = 7, 3, 0.9, 0.8
    buf = Rollout.allocate(T, A, 2, 1, "cpu")
    buf.rewards = torch.randn(T, A, generator=g)
    buf.values = torch.randn(T, A, generator=g)
    buf.dones = (torch.rand(T, A, generator=g) < 0.3).float()
    buf.next_value = torch.randn(A, generator=g)
    adv, ret = compute_gae(buf, gamma, lam)
    for a in range(A):
        for t in range(T):
            # sum over l of (gamma*lam)^l delta_{t+l}, stopping after a done
            total, coef = 0.0, 1.0
            for k in range(t, T):
                v_next = buf.next_value[a] if k == T - 1 else buf.values[k + 1, a]
                nonterminal = 1.0 - buf.dones[k, a]
                delta = buf.rewards[k, a] + gamma * v_next * nonterminal - buf.values[k, a]
                total += coef * delta
                coef *= gamma * lam * nonterminal
                if nonterminal == 0:
                    break
            assert adv[t, a].item() == pytest.approx(float(total), abs=1e-5)
    torch.testing.assert_close(ret, adv + buf.values)


def test_linear_decay_as_ml_agents():
    assert decayed("linear", 3e-4, 1e-10, 0, 100) == pytest.approx(3e-4)
    assert decayed("linear", 0.2, 0.1, 50, 100) == pytest.approx(0.15)
    assert decayed("linear", 5e-3, 1e-5, 100, 100) == pytest.approx(1e-5)
    assert decayed("linear", 5e-3, 1e-5, 500, 100) == pytest.approx(1e-5)  # past the end: the floor
    assert decayed("constant", 0.2, 0.1, 90, 100) == 0.2


def test_orthogonal_init_and_shared_trunk():
    net = ActorCritic(808, [3, 3, 3, 2], 128, 2, shared_trunk=True)
    w = net.actor_body[0].weight.detach()
    # orthogonal rows scaled by sqrt(2): W W^T = 2 I (128 rows of 808 inputs)
    torch.testing.assert_close(w @ w.T, 2 * torch.eye(128), atol=1e-4, rtol=0)
    assert net.critic_body is None
    logits, value = net(torch.zeros(5, 808))
    assert logits.shape == (5, 11) and value.shape == (5,)
    assert sum(p.numel() for p in ActorCritic(808, [3, 3, 3, 2], shared_trunk=False).parameters()) > sum(
        p.numel() for p in net.parameters()
    )


def test_short_run_learns_clearly_above_random(tmp_path):
    """The CI learning check: 4 robots, open floor, short episodes so that many end in a
    short run; after ~65k agent steps the average reward is far above the random
    policy's on the same worlds. Updates of 1024 agent steps (8 worlds), four times as
    many per step as updates of 4096 give: seeds 0-3 end at +4.5 to +5.7 against
    random's -3.9, 9 to 13 above their first window (with 4096, 80k steps end at +0.3
    and it took 160k steps, two and a half times the time, to clear the bars)."""
    overrides = {
        "mode": "local",
        "layout": "open",
        "world.n_robots": 4,
        "world.episode_length": 200,
        "ppo.max_steps": 65_536,
        "ppo.buffer_size": 1024,
        "ppo.time_horizon": 32,
        "ppo.batch_size": 512,
        "ppo.learning_rate": 1e-3,
        "ppo.summary_freq": 8192,
        "ppo.checkpoint_interval": 1_000_000,
    }
    cfg, run = make_run(tmp_path, "learn", overrides)
    result = train(cfg, run, progress=False)
    assert result["status"] == "completed" and result["skipped_updates"] == 0

    rows = [r for r in run.read_metrics() if math.isfinite(r["avg_reward"])]
    assert len(rows) >= 4
    first, last = rows[0]["avg_reward"], np.mean([r["avg_reward"] for r in rows[-2:]])

    random_policy = RandomPolicy(seed=0)
    random_reward = rollout_totals(
        random_policy, cfg, layout="open", mode="local", n_robots=4, steps=2000, seed=123, n_envs=10
    )["episode_reward"]
    print(f"random {random_reward:.2f}, first window {first:.2f}, last windows {last:.2f}")
    assert random_reward < -1.0  # random robots shoot each other
    assert last > random_reward + 3.0  # clearly above random ...
    assert last > first + 1.0  # ... and learnt during the run
    assert result["final_avg_reward"] == pytest.approx(rows[-1]["avg_reward"])


def _metrics_without_time(run):
    skip = {"wall_time", "steps_per_s"}
    return [{k: v for k, v in r.items() if k not in skip} for r in run.read_metrics()]


def test_same_seed_same_metrics(tmp_path):
    outs = []
    for name in ("a", "b"):
        cfg, run = make_run(tmp_path, name, {**TINY, "ppo.max_steps": 2048, "seed": 7})
        train(cfg, run, progress=False)
        outs.append(_metrics_without_time(run))
    assert len(outs[0]) == 4
    assert any(math.isfinite(r["avg_reward"]) for r in outs[0])
    np.testing.assert_equal(outs[0], outs[1])  # NaN == NaN here: the same empty windows
    cfg, run = make_run(tmp_path, "c", {**TINY, "ppo.max_steps": 2048, "seed": 8})
    train(cfg, run, progress=False)
    assert _metrics_without_time(run) != outs[0]


class PoisonedEnv(BatchEnv):
    """The real env, with one NaN written into one observation at one step: the only way
    to make a correct simulator produce the fault the trainer must survive."""

    poison_at = 40

    def step(self, actions):
        obs, rew, done, info = super().step(actions)
        self._count = getattr(self, "_count", 0) + 1
        if self._count == self.poison_at:
            obs = obs.copy()
            obs[0, 0, 3] = np.nan
        return obs, rew, done, info


def test_nan_observation_skips_the_update_and_never_reaches_a_checkpoint(tmp_path, monkeypatch):
    def make_poisoned(cfg, n_envs, seed, clock=0):
        return PoisonedEnv(
            cfg.world, cfg.ism, layout=cfg.layout, mode=cfg.mode, n_envs=n_envs, n_robots=cfg.world.n_robots, seed=seed
        )

    monkeypatch.setattr(trainer_mod, "make_env", make_poisoned)
    cfg, run = make_run(tmp_path, "nan", {**TINY, "ppo.max_steps": 1536})
    result = train(cfg, run, progress=False)
    assert result["status"] == "completed"
    assert result["skipped_updates"] == 1 and result["updates"] == 5
    assert "skipped update at 256 steps: NaN/Inf in observation" in (run.path / "train.log").read_text()
    for path in run.checkpoints() + [run.policy_path]:
        state = torch.load(path, weights_only=True)
        assert all(torch.isfinite(t).all() for t in state["model"].values())
    assert run.read_metrics()[-1]["skipped_updates"] == 1


def test_nan_loss_leaves_the_network_as_it_was():
    cfg = load_experiment(None, overrides=TINY)
    env = BatchEnv(cfg.world, cfg.ism, layout="open", mode="local", n_envs=2, n_robots=2, seed=0)
    net = ActorCritic(env.obs_dim, env.action_nvec)
    opt = torch.optim.Adam(net.parameters(), lr=1e-3)
    from ism_lab.rl.normalise import RunningMeanStd
    from ism_lab.rl.rollout import Collector

    norm = RunningMeanStd()
    collector = Collector(env, net, norm, 0.99, "cpu")
    buf = collector.collect(Rollout.allocate(16, 4, env.obs_dim, 4, "cpu"))
    before = trainer_mod.snapshot(net, opt, norm, trainer_mod.Counters())
    buf.rewards[3, 1] = float("inf")
    assert ppo_update(net, opt, collector.dist, norm, buf, cfg.ppo, 0.2, 0.0) is None
    trainer_mod.restore(before, net, opt, norm, with_rng=False)
    for k, v in net.state_dict().items():
        assert torch.equal(v, before["model"][k])
    buf.rewards[3, 1] = 0.0
    assert ppo_update(net, opt, collector.dist, norm, buf, cfg.ppo, 0.2, 0.0) is not None
