"""Eq. 1 events, the laser, freezing, walls and respawns in staged scenes with real physics."""

from pathlib import Path

import numpy as np
import pytest

from ism_lab.dashboard.memory import release_memory
from ism_lab.world.physics import RobotPhysics

from conftest import FIRE, FORWARD, NONE, act, staged_env


def drive(env, actions, steps):
    total = np.zeros(env.n_robots)
    info = None
    for _ in range(steps):
        _, r, _, info = env.step(actions)
        total += r[0]
    return total, info


def test_driving_into_a_package_collects_it_for_plus_two():
    env = staged_env([(0.0, 0.0, 0.0)], packages=[(4.0, 0.0)])
    total, _ = drive(env, act(env, FORWARD), 15)
    assert total[0] == 2.0
    assert env.world.stats["packages"][0, 0] == 1
    # the package reappeared elsewhere (respawn delay 0): still one package in the world
    snap = env.snapshot()
    assert len(snap["packages"]) == 1 and np.linalg.norm(snap["packages"][0] - [4.0, 0.0]) > 1e-6


def test_driving_into_a_trash_costs_two_and_uses_it_up():
    env = staged_env([(0.0, 0.0, 0.0)], trash=[(4.0, 0.0)])
    total, _ = drive(env, act(env, FORWARD), 15)
    assert total[0] == -2.0
    assert env.world.stats["trash_touched"][0, 0] == 1
    assert len(env.snapshot()["trash"]) == 1


def test_laser_cleans_trash_for_plus_point_two():
    env = staged_env([(0.0, 0.0, 0.0)], trash=[(15.0, 0.0)])
    _, r, _, _ = env.step(act(env, FIRE))
    assert np.isclose(r[0, 0], 0.2)
    assert env.world.stats["trash_cleaned"][0, 0] == 1


def test_laser_out_of_range_or_aside_misses():
    env = staged_env([(0.0, 0.0, 0.0)], trash=[(30.0, 0.0), (10.0, 5.0)])
    _, r, _, _ = env.step(act(env, FIRE))
    assert r[0, 0] == 0.0


def test_shooting_a_robot_costs_minus_two_each_decision_and_freezes_it():
    env = staged_env([(0.0, 0.0, 0.0), (10.0, 0.0, np.pi / 2)])
    _, r, _, _ = env.step(act(env, FIRE, NONE))
    assert r[0, 0] == -2.0 and r[0, 1] == 0.0
    assert env.snapshot()["frozen"][1]
    _, r, _, _ = env.step(act(env, FIRE, NONE))  # already frozen: still -2 for the shooter
    assert r[0, 0] == -2.0
    assert env.world.stats["robots_shot"][0, 0] == 2


def test_laser_acts_on_the_first_object_only():
    # a trash in front of a robot: the trash is cleaned, the robot behind is not hit
    env = staged_env([(0.0, 0.0, 0.0), (12.0, 0.0, 0.0)], trash=[(6.0, 0.0)])
    _, r, _, _ = env.step(act(env, FIRE, NONE))
    assert np.isclose(r[0, 0], 0.2) and not env.snapshot()["frozen"][1]
    # a robot in front of a trash: the robot is hit, the trash stays
    env = staged_env([(0.0, 0.0, 0.0), (6.0, 0.0, 0.0)], trash=[(12.0, 0.0)])
    _, r, _, _ = env.step(act(env, FIRE, NONE))
    assert r[0, 0] == -2.0 and env.world.stats["trash_cleaned"].sum() == 0
    assert np.allclose(env.snapshot()["trash"], [[12.0, 0.0]])


def test_laser_does_not_pass_through_walls():
    # simple_walls has a wall at x = -17 from y = -50 to 32
    env = staged_env([(-25.0, 0.0, 0.0)], trash=[(-10.0, 0.0)], layout="simple_walls")
    _, r, _, _ = env.step(act(env, FIRE))
    assert r[0, 0] == 0.0 and env.world.stats["trash_cleaned"].sum() == 0
    assert env.snapshot()["laser_lengths"][0] < 8.5  # the beam stopped at the wall


def test_frozen_robot_cannot_move_turn_or_shoot_for_40_decisions():
    env = staged_env([(0.0, 0.0, 0.0), (8.0, 0.0, 0.0)], trash=[(20.0, 0.0)])
    env.step(act(env, FIRE, NONE))
    assert env.snapshot()["frozen"][1]
    start = env.snapshot()
    try_everything = np.array([1, 1, 1, 1])
    for _ in range(40):
        _, r, _, _ = env.step(act(env, NONE, try_everything))
        snap = env.snapshot()
        assert np.allclose(snap["robots"][1], start["robots"][1], atol=1e-9)
        assert np.isclose(snap["headings"][1], start["headings"][1])
        assert not snap["lasers"][1] and r[0, 1] == 0.0
    assert not env.snapshot()["frozen"][1]
    env.step(act(env, NONE, try_everything))
    snap = env.snapshot()
    assert snap["lasers"][1] and not np.allclose(snap["robots"][1], start["robots"][1])


def test_walls_stop_robots():
    env = staged_env([(40.0, 0.0, 0.0)])  # facing the outer wall at x = 50
    for _ in range(100):
        env.step(act(env, FORWARD))
    x = env.snapshot()["robots"][0, 0]
    assert 47.0 < x < 49.5 + 1e-6  # half-thickness 0.5 + half the robot 1.0
    env = staged_env([(-25.0, 0.0, 0.0)], layout="simple_walls")  # interior wall at x = -17
    for _ in range(100):
        env.step(act(env, FORWARD))
    assert env.snapshot()["robots"][0, 0] < -17.0 - 1.4


def test_robots_collide_with_each_other():
    env = staged_env([(0.0, 0.0, 0.0), (6.0, 0.0, np.pi)])
    for _ in range(40):
        env.step(act(env, FORWARD, FORWARD))
    a, b = env.snapshot()["robots"]
    assert np.linalg.norm(a - b) >= 1.95


def test_turn_rate_follows_the_config():
    env = staged_env([(0.0, 0.0, 0.0)])
    env.step(act(env, [0, 0, 2, 0]))  # rotate left for one decision: 300 deg/s * 0.1 s
    assert np.isclose(env.snapshot()["headings"][0], np.radians(30.0), atol=1e-6)


def test_item_counts_stay_constant_under_respawn():
    from ism_lab.config import ISMConfig, WorldConfig
    from ism_lab.env import BatchEnv
    from ism_lab.policies import GreedyPolicy

    for delay in (0.0, 0.5):
        cfg = WorldConfig(respawn_delay=delay)
        env = BatchEnv(cfg, ISMConfig(), layout="office", mode="global", n_envs=4, n_robots=4, seed=3)
        pol = GreedyPolicy()
        obs = env.reset()
        consumed = 0
        for _ in range(300):
            obs, _, _, info = env.step(pol(obs))
            consumed += info["packages"].sum() + info["trash_touched"].sum() + info["trash_cleaned"].sum()
            w = env.world
            assert w.packages.alive.sum(axis=1).tolist() == [25] * 4
            assert w.trash.alive.sum(axis=1).tolist() == [10] * 4
            if delay == 0:
                assert w.packages.active.all() and w.trash.active.all()
            on_floor = np.concatenate([w.packages.pos[w.packages.active], w.trash.pos[w.trash.active]])
            assert env.layout.is_free(on_floor, cfg.item_radius * 0.99).all()
        assert consumed > 0


def _resident_mb() -> float:
    for line in open("/proc/self/status"):
        if line.startswith("VmRSS:"):
            return int(line.split()[1]) / 1024
    raise RuntimeError("no VmRSS in /proc/self/status")


@pytest.mark.skipif(not Path("/proc/self/status").is_file(), reason="reads resident memory from /proc")
def test_a_long_run_of_physics_steps_does_not_grow_memory():
    """A dashboard runs for hours: stepping must not leak. pymunk 7.3 never frees a
    batch buffer's C arrays, so one new buffer per step leaked about 150 bytes a step
    (+4.5 MB over these steps; a 30-minute soak's trainer grew by 100 MB)."""
    physics = RobotPhysics(n_envs=4, walls=np.zeros((0, 2, 2)), thickness=1.0, robot_size=1.0, robot_mass=1.0)
    for e in range(4):
        for i in range(5):
            physics.add_robot(e, (3.0 * i + 2, 2.0), 0.0)
    vel, ang, force = np.zeros((4, 5, 2)), np.zeros((4, 5)), np.ones((4, 5, 2))

    def run(n):
        for _ in range(n):
            physics.drive(vel, ang, force)
            physics.step(0.02)
        pos, angle, v = physics.poses()
        physics.set_poses(pos, angle, v)
        release_memory()
        return _resident_mb()

    before = run(2_000)  # warm: numpy and pymunk caches
    after = run(30_000)
    assert after - before < 1.5, f"resident memory grew {after - before:.1f} MB over 30,000 physics steps"
