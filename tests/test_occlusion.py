"""`world.sensing.occlusion`: walls block the view, in the local grid and in what a robot
uploads to the hub (off by default, as in the paper)."""

import json

import numpy as np

from ism_lab.config import CommConfig
from ism_lab.ism import ism_shared
from ism_lab.ism.sensing import CHANNELS

from conftest import staged_env

PACKAGES = CHANNELS.index("packages")


def one_wall(tmp_path):
    f = tmp_path / "one_wall.yaml"
    f.write_text(json.dumps({"name": "one_wall", "walls": [[[5.0, -6.0], [5.0, 6.0]]]}))
    return str(f)


def scene(tmp_path, occlusion, comm=None):
    # robot at the origin facing +x; a wall at x = 5; a package behind it at (8, 0) and one
    # beside the robot at (0, 6), both inside the 20 x 20 sensing square; a second robot
    # behind the wall at (9, 3)
    env = staged_env(
        [(0.0, 0.0, 0.0), (9.0, 3.0, np.pi)],
        packages=[(8.0, 0.0), (0.0, 6.0)],
        layout=one_wall(tmp_path),
        sensing={"occlusion": occlusion},
    )
    if comm is not None:
        env.set_comm(comm)
    return env


def grid(obs, robot=0):
    return obs[0, robot, :500].reshape(5, 10, 10)


def test_without_occlusion_walls_do_not_block_the_view(tmp_path):
    env = scene(tmp_path, occlusion=False)
    g = grid(env.observe())
    assert g[PACKAGES].sum() == 2 and g[CHANNELS.index("robots")].sum() == 1
    assert env.ism("shared")[0, 1].sum() == 2


def test_with_occlusion_an_object_behind_a_wall_is_not_observed(tmp_path):
    env = scene(tmp_path, occlusion=True)
    g = grid(env.observe())
    assert g[PACKAGES].sum() == 1  # only the one beside it
    assert g[CHANNELS.index("robots")].sum() == 0  # robot 1 stands behind the wall
    assert g[CHANNELS.index("walls")].any()  # the wall itself is known
    # ISM-Shared counts the package robot 1 sees from its side, not the hidden one twice
    snap = env.snapshot()
    assert env.ism("shared")[0, 1].sum() == 2
    alone = ism_shared(snap["robots"][:1], snap["headings"][:1], snap["packages"], snap["trash"], walls=snap["walls"])
    assert alone[1].sum() == 1  # robot 0 alone misses (8, 0)


def test_with_occlusion_the_uploads_leave_out_what_a_wall_hides(tmp_path):
    env = scene(tmp_path, occlusion=True, comm=CommConfig(offline=[1]))
    env.step(np.zeros((1, 2, 4), dtype=np.int64))
    # robot 1 is silent: only robot 0's upload reaches the hub, and it cannot see (8, 0)
    assert env.ism("shared")[0, 1].sum() == 1
    env = scene(tmp_path, occlusion=False, comm=CommConfig(offline=[1]))
    env.step(np.zeros((1, 2, 4), dtype=np.int64))
    assert env.ism("shared")[0, 1].sum() == 2


def test_occlusion_can_be_switched_on_and_off_while_the_world_runs(tmp_path):
    env = scene(tmp_path, occlusion=False)
    assert grid(env.set_occlusion(True))[PACKAGES].sum() == 1
    env.step(np.zeros((1, 2, 4), dtype=np.int64))
    assert env.world_cfg.sensing.occlusion and grid(env.observe())[PACKAGES].sum() == 1
    assert grid(env.set_occlusion(False))[PACKAGES].sum() == 2
