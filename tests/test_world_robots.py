"""A robot's state travels with it: through the dashboard's add and remove, and a new
episode starts every robot afresh."""

import numpy as np
import pytest

from ism_lab.config import MAX_TEAM, ISMConfig, WorldConfig
from ism_lab.env import BatchEnv
from ism_lab.errors import UserError

from conftest import FIRE, NONE, act, staged_env


def test_removing_a_robot_keeps_every_other_robots_state_and_an_added_one_starts_fresh():
    # robot 0 shoots robot 1, which is frozen for 40 decisions; robot 2 drives around
    env = staged_env([(0.0, 0.0, 0.0), (10.0, 0.0, np.pi / 2), (-20.0, 20.0, 0.0)])
    env.step(act(env, FIRE, NONE, NONE))
    for _ in range(5):
        env.step(act(env, NONE, NONE, [1, 1, 0, 0]))
    before = env.snapshot()
    sums = {k: v[0].copy() for k, v in env.world.stats.items()}
    assert before["frozen"].tolist() == [False, True, False] and sums["robots_shot"].tolist() == [1, 0, 0]

    assert env.add_robot(0, (-20.0, -20.0), 1.0) == 3
    snap = env.snapshot()
    np.testing.assert_array_equal(snap["robots"][:3], before["robots"])
    assert snap["robots"][3].tolist() == [-20.0, -20.0] and snap["headings"][3] == 1.0
    assert not snap["frozen"][3] and not snap["lasers"][3] and snap["laser_lengths"][3] == 0.0
    assert all(v[0, 3] == 0.0 for v in env.world.stats.values())

    env.remove_robot(0, 0)  # the shooter goes: robot 1 is robot 0 now, and so on
    snap = env.snapshot()
    np.testing.assert_array_equal(snap["robots"][:2], before["robots"][1:])
    np.testing.assert_array_equal(snap["headings"][:2], before["headings"][1:])
    assert snap["frozen"].tolist() == [True, False, False]
    for k, v in env.world.stats.items():
        np.testing.assert_array_equal(v[0], np.append(sums[k][1:], 0.0))

    # the frozen robot is still frozen for the rest of its 40 decisions, then acts again
    for _ in range(34):
        env.step(act(env, [1, 0, 0, 1], NONE, NONE))
    assert env.snapshot()["frozen"][0] and not env.snapshot()["lasers"][0]
    env.step(act(env, [1, 0, 0, 1], NONE, NONE))
    assert not env.snapshot()["frozen"][0]
    env.step(act(env, [1, 0, 0, 1], NONE, NONE))
    assert env.snapshot()["lasers"][0]


def test_a_new_episode_starts_every_robot_at_rest_unfrozen_with_its_laser_off():
    env = staged_env([(0.0, 0.0, 0.0), (10.0, 0.0, np.pi / 2)], episode_length=3)
    env.step(act(env, FIRE, NONE))
    env.step(act(env, FIRE, NONE))
    _, _, done, info = env.step(act(env, FIRE, NONE))  # the episode ends with a beam out
    assert done[0] and info["episodes"]["robots_shot"].tolist() == [3.0, 0.0]
    snap = env.snapshot()
    assert not snap["frozen"].any() and not snap["lasers"].any() and (snap["laser_lengths"] == 0.0).all()
    assert (env.world.vel == 0.0).all() and all((v == 0.0).all() for v in env.world.stats.values())


def test_a_team_has_at_most_max_team_robots_however_it_grows():
    env = BatchEnv(WorldConfig(), ISMConfig(), layout="open", n_envs=1, n_robots=MAX_TEAM, seed=0)
    with pytest.raises(UserError, match=f"at most {MAX_TEAM}"):
        env.add_robot(0, (0.0, 0.0))
    with pytest.raises(UserError, match=f"between 1 and {MAX_TEAM}"):
        env.set_team_size(MAX_TEAM + 1)
    with pytest.raises(UserError, match=f"between 1 and {MAX_TEAM}"):
        BatchEnv(WorldConfig(), ISMConfig(), n_envs=1, n_robots=MAX_TEAM + 1)
    with pytest.raises(ValueError, match=f"less than or equal to {MAX_TEAM}"):
        WorldConfig(n_robots=MAX_TEAM + 1)
    assert env.n_robots == MAX_TEAM
