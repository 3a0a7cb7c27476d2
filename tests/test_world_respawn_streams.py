"""Worlds built alike stay alike whatever their robots do (the arena's floors): with a
`respawn_seed`, the k-th respawn of every item slot lands at the same place, and every
episode starts its robots at the same places, however differently the robots play."""

import numpy as np

from ism_lab.config import load_experiment
from ism_lab.env import BatchEnv


def _play(actions_of, steps=450, respawn_seed=11):
    cfg = load_experiment(None, overrides={"world.episode_length": 150, "world.n_robots": 4})
    env = BatchEnv(cfg.world, cfg.ism, layout="open", mode="local", n_envs=1, seed=5, respawn_seed=respawn_seed)
    env.reset()
    rng = np.random.default_rng(0)
    places = {kind: [[] for _ in range(getattr(env.world, kind).pos.shape[1])] for kind in ("packages", "trash")}
    starts, collected = [], 0
    for _ in range(steps):
        before = {kind: getattr(env.world, kind).pos[0].copy() for kind in places}
        _, _, done, info = env.step(actions_of(rng, env))
        collected += int(info["packages"].sum())
        for kind in places:
            moved = np.flatnonzero((getattr(env.world, kind).pos[0] != before[kind]).any(axis=1))
            for s in moved:
                places[kind][s].append(getattr(env.world, kind).pos[0, s].round(9).tolist())
        if done[0]:
            starts.append(env.world.pos[0].copy())
    return places, starts, collected


def _greedy_ish(rng, env):  # drive forward, turning at random: collects a lot
    a = np.zeros((1, env.n_robots, 4), dtype=np.int64)
    a[..., 0] = 1
    a[..., 2] = rng.integers(0, 3, size=env.n_robots)
    return a


def _random(rng, env):
    return rng.integers(0, env.action_nvec, size=(1, env.n_robots, 4))


def test_the_kth_respawn_of_a_slot_lands_at_the_same_place_on_every_floor():
    a_places, a_starts, a_got = _play(_greedy_ish)
    b_places, b_starts, b_got = _play(_random)
    assert a_got != b_got and a_got > 5 and b_got > 0  # the floors played differently
    compared = 0
    for kind in a_places:
        for a, b in zip(a_places[kind], b_places[kind]):
            n = min(len(a), len(b))
            assert a[:n] == b[:n], kind
            compared += n
    assert compared >= 5
    assert len(a_starts) == len(b_starts) == 3
    for a, b in zip(a_starts, b_starts):
        np.testing.assert_array_equal(a, b)


def test_without_a_respawn_seed_respawns_follow_the_worlds_generator():
    # training's worlds: one generator per batch, as before (the same seed, the same run)
    a_places, _, _ = _play(_greedy_ish, respawn_seed=None)
    b_places, _, _ = _play(_random, respawn_seed=None)
    differs = any(
        a[: min(len(a), len(b))] != b[: min(len(a), len(b))]
        for kind in a_places
        for a, b in zip(a_places[kind], b_places[kind])
    )
    assert differs
