"""Eq. 2, ISM-Global, ISM-Shared (Algorithm 1) and the sensing square."""

import numpy as np

from ism_lab.ism import ism_cell, ism_global, ism_shared
from ism_lab.ism.sensing import CHANNELS

from conftest import staged_env


def test_eq2_cells_at_the_edges():
    assert ism_cell(-50.0) == 0
    assert ism_cell(50.0) == 9  # the far edge lands in the last cell
    assert ism_cell(-40.0) == 1 and ism_cell(-40.0001) == 0
    assert ism_cell(0.0) == 5 and ism_cell(-0.001) == 4
    assert ism_cell(49.999) == 9
    assert ism_cell(np.array([-50.0, 50.0]), floor=100.0, grid=4).tolist() == [0, 3]


def test_ism_global_counts_every_object_row_x_column_y():
    rng = np.random.default_rng(0)
    robots, packages, trash = rng.uniform(-50, 50, (4, 2)), rng.uniform(-50, 50, (25, 2)), rng.uniform(-50, 50, (10, 2))
    m = ism_global(robots, packages, trash)
    assert m.shape == (3, 10, 10) and m.dtype == np.float32
    assert m.sum(axis=(1, 2)).tolist() == [4, 25, 10]
    one = ism_global(np.array([[-45.0, 35.0]]), np.zeros((0, 2)), np.array([[50.0, -50.0]]))
    assert one[0, 0, 8] == 1 and one[2, 9, 0] == 1 and one.sum() == 2


def test_ism_shared_counts_a_package_seen_by_two_robots_once():
    robots = np.array([[0.0, 0.0], [4.0, 0.0]])
    headings = np.array([0.0, np.pi])
    packages = np.array([[2.0, 1.0]])  # inside both sensing squares
    m = ism_shared(robots, headings, packages, np.zeros((0, 2)))
    assert m[1].sum() == 1


def test_ism_shared_ignores_unseen_items_and_counts_every_robot():
    robots = np.array([[-40.0, -40.0], [40.0, 40.0], [0.0, 0.0]])
    headings = np.zeros(3)
    packages = np.array([[-35.0, -35.0], [20.0, -20.0]])  # first seen, second seen by none
    trash = np.array([[0.0, 25.0], [38.0, 45.0]])  # second seen by robot 1
    m = ism_shared(robots, headings, packages, trash)
    assert m[0].sum() == 3  # every robot, seen or not
    assert m[1].sum() == 1 and m[1][ism_cell(-35.0), ism_cell(-35.0)] == 1
    assert m[2].sum() == 1 and m[2][ism_cell(38.0), ism_cell(45.0)] == 1
    g = ism_global(robots, packages, trash)
    assert g[1].sum() == 2 and g[2].sum() == 2


def test_sensing_square_turns_with_the_robot():
    # A package 9 units ahead and 9 to the side is inside the square when the robot faces
    # +x (the square's corner reaches (10, 10)), but a package at 13 along the diagonal is
    # seen only when the robot is turned 45 degrees (the square's corner then points there).
    p = np.array([[9.0, 9.0]])
    robots = np.zeros((1, 2))
    assert ism_shared(robots, np.array([0.0]), p, np.zeros((0, 2)))[1].sum() == 1
    far = np.array([[9.5, 9.5]]) * 1.0  # 13.4 from the robot
    assert ism_shared(robots, np.array([0.0]), far, np.zeros((0, 2)))[1].sum() == 1
    assert ism_shared(robots, np.array([np.pi / 4]), far, np.zeros((0, 2)))[1].sum() == 0
    side = np.array([[0.0, 13.0]])
    assert ism_shared(robots, np.array([0.0]), side, np.zeros((0, 2)))[1].sum() == 0
    assert ism_shared(robots, np.array([np.pi / 4]), side, np.zeros((0, 2)))[1].sum() == 1


def test_local_grid_is_egocentric():
    """The same package shows in the cell straight ahead whatever the heading."""
    C = 10
    for heading in (0.0, 1.0, -2.5):
        ahead = np.array([np.cos(heading), np.sin(heading)]) * 7.0
        env = staged_env([(0.0, 0.0, heading)], packages=[tuple(ahead)], mode="local")
        obs = env.observe()[0, 0]
        grid = obs[: len(CHANNELS) * C * C].reshape(len(CHANNELS), C, C)
        pk = np.argwhere(grid[CHANNELS.index("packages")])
        assert pk.tolist() == [[8, 5]] or pk.tolist() == [[8, 4]]  # x = 7 ahead -> row 8, centre column
        assert grid[CHANNELS.index("packages")].sum() == 1


def test_walls_channel_and_frozen_channel():
    env = staged_env([(45.0, 0.0, 0.0), (40.0, 0.0, 0.0)], mode="local")
    grid = env.observe()[0, 0, :500].reshape(5, 10, 10)
    walls = grid[CHANNELS.index("walls")]
    assert walls[9].all() and walls[7].any()  # the outer wall at x = 50 is ahead
    assert not walls[:4].any()  # nothing behind
    assert grid[CHANNELS.index("robots")].sum() == 1  # robot 1 behind robot 0
    env.world.frozen_left[0, 1] = 5
    grid = env.observe()[0, 0, :500].reshape(5, 10, 10)
    assert grid[CHANNELS.index("frozen_robots")].sum() == 1


def test_env_ism_is_what_the_public_functions_compute():
    """One code path: the ISM in the observation equals ism_global / ism_shared."""
    from ism_lab.config import ISMConfig, WorldConfig
    from ism_lab.env import BatchEnv

    for mode in ("global", "shared"):
        env = BatchEnv(WorldConfig(), ISMConfig(), layout="office", mode=mode, n_envs=3, n_robots=5, seed=1)
        obs = env.reset()
        rng = np.random.default_rng(0)
        for _ in range(20):
            obs, *_ = env.step(rng.integers(0, env.action_nvec, size=(3, 5, 4)))
        for e in range(3):
            s = env.snapshot(e)
            if mode == "global":
                want = ism_global(s["robots"], s["packages"], s["trash"])
            else:
                want = ism_shared(s["robots"], s["headings"], s["packages"], s["trash"])
            got = obs[e, :, -300:].reshape(5, 3, 10, 10)
            for n in range(5):
                np.testing.assert_array_equal(got[n], want)
