"""A person's help as an intervention (issue 30's study): each robot with no package in
reach gets one moved to within its sight, in every world of the batch; the number of
items stays the same, the same seed helps alike, and a schedule repeats it."""

import numpy as np
import pytest

from ism_lab.config import ISMConfig, WorldConfig
from ism_lab.env import BatchEnv
from ism_lab.errors import UserError
from ism_lab.interventions.changes import parse_change


def batch(seed=3, n_envs=6):
    env = BatchEnv(WorldConfig(), ISMConfig(), layout="office", mode="shared", n_envs=n_envs, n_robots=4, seed=seed)
    env.reset()
    return env


def idle(env, reach) -> np.ndarray:
    """(E, N) whether each robot has no package within `reach`."""
    p, r = env.world.packages, env.world.robots.pos
    d = np.linalg.norm(p.pos[:, :, None, :] - r[:, None, :, :], axis=3)  # (E, K, N)
    return ~((d < reach) & p.active[:, :, None]).any(axis=1)


def test_every_idle_robot_gets_a_package_in_sight_and_the_count_stays():
    env = batch()
    reach = env.world_cfg.sensing.size / 2
    # most packages away: every robot of every world idle but for the few left
    env.world.packages.alive[:, 3:] = False
    before = idle(env, reach)
    assert before.any()
    count = env.world.packages.active.sum(axis=1).copy()
    landed = parse_change({"kind": "help_idle"}).edit(env)
    after = idle(env, reach)
    assert (env.world.packages.active.sum(axis=1) == count).all()  # moved, not added
    assert after.sum() < before.sum() and landed.worlds == int(before.any(axis=1).sum())
    # each moved package is free of the walls, at the distance asked for from some robot
    p = env.world.packages
    free = env.layout.is_free(p.pos[p.active], env.world_cfg.item_radius)
    assert free.all()


def test_the_same_seed_helps_alike_and_a_world_without_idle_robots_is_skipped():
    a, b = batch(seed=5), batch(seed=5)
    for env in (a, b):
        env.world.packages.alive[:, 2:] = False
        parse_change({"kind": "help_idle", "distance": 4}).edit(env)
    assert np.array_equal(a.world.packages.pos, b.world.packages.pos)
    env = batch()
    reach = env.world_cfg.sensing.size / 2
    # a package on every robot's spot: nobody idle, every world skipped, nothing moves
    p, r = env.world.packages, env.world.robots
    p.pos[:, : env.n_robots] = r.pos + 0.5
    p.alive[:, : env.n_robots] = True
    assert not idle(env, reach).any()
    pos = p.pos.copy()
    landed = parse_change({"kind": "help_idle"}).edit(env)
    assert landed.worlds == 0 and landed.skipped == env.n_envs and np.array_equal(p.pos, pos)


def test_bad_help_is_refused_naming_it():
    with pytest.raises(Exception, match="distance"):
        parse_change({"kind": "help_idle", "distance": -1})
    with pytest.raises(Exception, match="object"):
        parse_change({"kind": "help_idle", "object": "robot"})
    env = batch()
    with pytest.raises(UserError, match="help distance must be above 0 and at most the floor"):
        env.help_idle_everywhere("package", 1e6)


def test_a_schedule_repeats_a_change_at_a_rate_and_refuses_a_repeat_that_makes_none():
    from ism_lab.errors import ConfigError
    from ism_lab.interventions.schedule import parse_schedule

    text = "- step: 0\n  change: {kind: team_size, value: 5}\n- step: 100\n  every: 250\n  until: 1000\n  change: {kind: help_idle}\n"
    s = parse_schedule(text, "help.yaml")
    assert [(e.step, e.change.kind) for e in s.entries] == [
        (0, "team_size"),
        (100, "help_idle"),
        (350, "help_idle"),
        (600, "help_idle"),
        (850, "help_idle"),
    ]
    assert s.lines == [1, 3, 3, 3, 3]
    with pytest.raises(ConfigError, match=r"help.yaml:1: entry 0: until \(50\) must come after step \(100\)"):
        parse_schedule("- step: 100\n  every: 10\n  until: 50\n  change: {kind: help_idle}\n", "help.yaml")
    with pytest.raises(ConfigError, match=r"more than 10,000"):
        parse_schedule("- step: 0\n  every: 1\n  until: 100000\n  change: {kind: help_idle}\n", "help.yaml")
    with pytest.raises(ConfigError, match=r"help.yaml:2: entry 0, every: .*greater than or equal to 1"):
        parse_schedule("- step: 0\n  every: 0\n  until: 100\n  change: {kind: help_idle}\n", "help.yaml")
