"""render() of the environment API: the PettingZoo parallel and AEC envs (and, in
test_benchmarl.py, the TorchRL env) draw the current decision with the theatre's one
drawing code (ism_lab/drawing/frames.py), in the modes Gymnasium's and PettingZoo's video
wrappers use."""

import warnings

import numpy as np
import pytest
from pettingzoo.test import render_test

from ism_lab.drawing.palette import FROZEN, ROBOT
from ism_lab.env import aec_env, parallel_env
from ism_lab.errors import UserError


def _robot_pixels(frame: np.ndarray) -> int:
    return int(np.all(frame == ROBOT, axis=-1).sum() + np.all(frame == FROZEN, axis=-1).sum())


def test_pettingzoos_own_render_test_passes_on_the_aec_env():
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)  # "human" on this screenless machine says so
        render_test(lambda render_mode=None: aec_env(render_mode=render_mode, episode_length=8, n_robots=3))


def test_rgb_array_is_the_current_decision_of_the_parallel_env():
    env = parallel_env(render_mode="rgb_array", n_robots=3, seed=4, episode_length=6)
    assert env.metadata["render_modes"] == ["rgb_array", "human"] and env.metadata["render_fps"] > 0
    env.reset()
    first = env.render()
    assert first.dtype == np.uint8 and first.ndim == 3 and first.shape[2] == 3
    assert first.shape[0] % 2 == 0 and first.shape[1] % 2 == 0  # what yuv420p video (mp4) needs
    assert _robot_pixels(first) > 0
    # a decision later the robots have moved, and the picture with them
    env.step({a: np.array([1, 0, 1, 0]) for a in env.agents})
    second = env.render()
    assert second.shape == first.shape and not np.array_equal(first, second)
    # the same seed, the same pictures
    twin = parallel_env(render_mode="rgb_array", n_robots=3, seed=4, episode_length=6)
    twin.reset()
    assert np.array_equal(twin.render(), first)


def test_the_picture_follows_the_team_size_and_the_layout():
    small = parallel_env(render_mode="rgb_array", n_robots=1, seed=0)
    small.reset()
    big = parallel_env(render_mode="rgb_array", n_robots=8, seed=0)
    big.reset()
    assert _robot_pixels(big.render()) > 4 * _robot_pixels(small.render())
    office = parallel_env(layout="office", render_mode="rgb_array", n_robots=1, seed=0)
    office.reset()
    from ism_lab.drawing.palette import WALL

    walls = [int(np.all(e.render() == WALL, axis=-1).sum()) for e in (small, office)]
    assert walls[1] > walls[0] > 0  # the outer walls in both, the office's rooms in one


def test_human_without_a_screen_says_so_and_an_unknown_mode_is_refused():
    env = parallel_env(render_mode="human", n_robots=2)
    env.reset()
    with pytest.warns(UserWarning, match="no screen"):
        assert env.render() is None
    with pytest.raises(UserError, match="unknown render_mode 'video'"):
        parallel_env(render_mode="video")
    plain = parallel_env(n_robots=2)
    plain.reset()
    with pytest.warns(UserWarning, match="without a render_mode"):
        assert plain.render() is None
