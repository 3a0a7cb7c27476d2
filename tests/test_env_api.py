"""The batch env and the PettingZoo env: shapes, determinism, team size, bad actions."""

import numpy as np
import pytest
from pettingzoo.test import parallel_api_test

from ism_lab.config import ISMConfig, WorldConfig
from ism_lab.env import BatchEnv, parallel_env
from ism_lab.errors import UserError
from ism_lab.methods import MODES


def rollout(seed, steps=300, mode="shared", layout="office"):
    env = BatchEnv(WorldConfig(), ISMConfig(), layout=layout, mode=mode, n_envs=4, n_robots=4, seed=seed)
    obs = env.reset()
    rng = np.random.default_rng(seed)
    trace = []
    for _ in range(steps):
        obs, r, d, _ = env.step(rng.integers(0, env.action_nvec, size=(4, 4, 4)))
        trace.append((obs.copy(), r.copy(), env.snapshot(2)["robots"].copy()))
    return trace


def test_same_seed_same_trajectory_over_many_steps():
    a, b = rollout(7), rollout(7)
    for (oa, ra, pa), (ob, rb, pb) in zip(a, b):
        np.testing.assert_array_equal(oa, ob)
        np.testing.assert_array_equal(ra, rb)
        np.testing.assert_array_equal(pa, pb)
    c = rollout(8)
    assert not np.array_equal(a[-1][2], c[-1][2])


@pytest.mark.parametrize("mode,dim", [("local", 508), ("global", 808), ("shared", 808)])
def test_observation_size_does_not_depend_on_team_size(mode, dim):
    env = BatchEnv(WorldConfig(), ISMConfig(), layout="simple_walls", mode=mode, n_envs=2, n_robots=4, seed=0)
    assert env.obs_dim == dim and env.reset().shape == (2, 4, dim)
    for n in (1, 3, 5, 16):
        obs = env.set_team_size(n)
        assert obs.shape == (2, n, dim)
        obs, r, d, _ = env.step(np.zeros((2, n, 4), dtype=np.int64))
        assert obs.shape == (2, n, dim) and r.shape == (2, n)
    single = BatchEnv(WorldConfig(), ISMConfig(), mode=mode, n_envs=1, n_robots=2, seed=0)
    single.add_robot(0, (10.0, 10.0))
    assert single.observe().shape == (1, 3, dim)
    single.remove_robot(0, 0)
    assert single.observe().shape == (1, 2, dim)


def test_episode_ends_after_episode_length_with_auto_reset_and_stats():
    cfg = WorldConfig(episode_length=30)
    env = BatchEnv(cfg, ISMConfig(), mode="local", n_envs=3, n_robots=2, seed=0)
    env.reset()
    rng = np.random.default_rng(0)
    total = np.zeros((3, 2))
    for t in range(30):
        obs, r, d, info = env.step(rng.integers(0, env.action_nvec, size=(3, 2, 4)))
        total += r
        assert d.all() == (t == 29)
    eps = info["episodes"]
    assert len(eps["reward"]) == 6 and (eps["length"] == 30).all()
    np.testing.assert_allclose(np.sort(eps["reward"]), np.sort(total.ravel()), atol=1e-4)
    assert info["final_obs"].shape == (3, 2, env.obs_dim)
    assert (env.world.t == 0).all() and (env.world.stats["reward"] == 0).all()


def test_bad_actions_get_clear_errors():
    env = BatchEnv(WorldConfig(), ISMConfig(), n_envs=2, n_robots=3, seed=0)
    env.reset()
    with pytest.raises(UserError, match="shape"):
        env.step(np.zeros((2, 4, 4), dtype=int))
    bad = np.zeros((2, 3, 4), dtype=int)
    bad[1, 2, 3] = 2
    with pytest.raises(UserError, match="out of range"):
        env.step(bad)
    with pytest.raises(UserError, match="integers"):
        env.step(np.full((2, 3, 4), 0.5))


def test_live_edits_validate_points():
    env = BatchEnv(WorldConfig(), ISMConfig(), layout="office", n_envs=1, n_robots=2, seed=0)
    with pytest.raises(UserError, match="outside the floor"):
        env.place_item(0, "package", (60.0, 0.0))
    with pytest.raises(UserError, match="wall"):
        env.place_item(0, "trash", (-30.0, 5.0))  # on the corridor's north wall
    with pytest.raises(UserError, match="unknown item kind"):
        env.place_item(0, "banana", (0.0, 0.0))
    k = env.place_item(0, "package", (30.0, 30.0))
    assert any(np.allclose(p, (30.0, 30.0)) for p in env.snapshot()["packages"])
    assert env.remove_nearest(0, (30.2, 30.0)) == ("package", k)
    assert len(env.snapshot()["packages"]) == 25


def test_snapshot_never_changes_the_world():
    env = BatchEnv(WorldConfig(), ISMConfig(), n_envs=1, n_robots=4, seed=0)
    s1 = env.snapshot()
    s1["robots"][:] = 99.0
    s2 = env.snapshot()
    assert not np.any(s2["robots"] == 99.0)
    assert set(s2) >= {"robots", "headings", "frozen", "lasers", "packages", "trash", "walls"}
    assert s2["walls"].shape[1:] == (2, 2)


@pytest.mark.parametrize("mode", MODES)
def test_pettingzoo_parallel_api(mode):
    env = parallel_env(layout="office", n_robots=5, mode=mode, seed=0, episode_length=40)
    parallel_api_test(env, num_cycles=100)


def test_pettingzoo_multi_step_determinism_and_team_size():
    def run(seed):
        env = parallel_env(layout="simple_walls", n_robots=3, mode="global", seed=seed)
        obs, _ = env.reset(seed=seed)
        rng = np.random.default_rng(0)
        out = []
        for _ in range(150):
            acts = {a: rng.integers(0, 3, size=4) % env.action_space(a).nvec for a in env.agents}
            obs, rew, term, trunc, info = env.step(acts)
            out.append(np.stack([obs[a] for a in sorted(obs)]))
        return np.stack(out)

    np.testing.assert_array_equal(run(5), run(5))
    env = parallel_env(n_robots=3)
    obs, _ = env.reset(options={"n_robots": 6})
    assert len(env.agents) == 6 and obs["robot_5"].shape == env.observation_space("robot_5").shape


def test_the_ism_can_reach_the_robots_scaled_or_clipped():
    from ism_lab.config import ISMConfig, WorldConfig

    def ism_part(**ism):
        env = BatchEnv(WorldConfig(), ISMConfig(**ism), layout="open", mode="global", n_envs=2, n_robots=4, seed=1)
        return env.reset()[..., 508:], env.ism("global")

    counts, matrix = ism_part()
    assert counts.max() > 1 and np.array_equal(counts[:, 0], matrix.reshape(2, -1))  # the paper's counts
    scaled, _ = ism_part(scale=0.25)
    np.testing.assert_allclose(scaled, counts * 0.25)
    presence, matrix = ism_part(clip=1.0)
    np.testing.assert_array_equal(presence, np.minimum(counts, 1.0))
    assert matrix.max() > 1  # the hub's matrix itself is unchanged
