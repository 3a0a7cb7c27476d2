"""ISM-Shared over a lossy network (`comm`, ism_lab/ism/hub.py): a perfect network is the
paper's Algorithm 1; drops, delays, silent robots, lost broadcasts and forgetting behave
as the config says; the newer upload wins for what it saw; bad values are refused."""

import numpy as np
import pytest

from ism_lab.config import CommConfig, ISMConfig, WorldConfig, load_experiment
from ism_lab.env import BatchEnv
from ism_lab.errors import ConfigError, UserError
from ism_lab.ism.hub import Hub

ISM_SLICE = slice(508, 808)


def run(comm=None, steps=30, n_envs=6, seed=4, layout="office", hub_seed=None):
    """The ISM part of every robot's observation at every decision, (T, E, N, 300), and
    the hub's matrix (T, E, 300) when there is a hub, for fixed random actions.
    hub_seed: the hub's network draws from a generator of that seed instead (the same
    worlds, another network)."""
    env = BatchEnv(
        WorldConfig(), ISMConfig(), layout=layout, mode="shared", n_envs=n_envs, n_robots=4, seed=seed, comm=comm
    )
    rng = np.random.default_rng(0)
    obs, held = [env.reset()[..., ISM_SLICE]], [env.ism("shared").reshape(n_envs, -1).copy()]
    if hub_seed is not None:  # after reset, which makes the hub afresh
        env.hub.rng = np.random.default_rng(hub_seed)
    for _ in range(steps):
        o, *_ = env.step(rng.integers(0, env.action_nvec, size=(n_envs, 4, 4)))
        obs.append(o[..., ISM_SLICE])
        held.append(env.ism("shared").reshape(n_envs, -1).copy())
    return np.array(obs), np.array(held), env


def test_a_perfect_network_through_the_hub_is_algorithm_1():
    direct, _, env = run(CommConfig())
    assert env.hub is None
    # the same worlds through a hub that in practice loses nothing (a loss rate of 1e-12
    # is not "perfect", so the env takes the hub's path): the same numbers, every decision
    through_hub, _, env = run(CommConfig(broadcast_drop=1e-12))
    assert env.hub is not None
    np.testing.assert_array_equal(through_hub, direct)


def test_a_delay_of_d_decisions_shows_the_world_as_it_was_d_decisions_ago():
    direct, _, _ = run(CommConfig())
    late, held, _ = run(CommConfig(delay=5))
    # what the hub holds at decision t is Algorithm 1's matrix of decision t - 5
    np.testing.assert_array_equal(held[5:], direct[:-5, :, 0])
    np.testing.assert_array_equal(late[5:], direct[:-5])
    assert not late[:5].any()  # nothing has arrived yet: the robots act on zeros


def test_lost_uploads_leave_the_hub_with_older_news():
    direct, _, _ = run(CommConfig())
    lossy, held, env = run(CommConfig(drop=0.5))
    assert not np.array_equal(lossy, direct)
    # the robots layer counts each robot whose upload the hub holds, once
    robots_counted = held[:, :, :100].sum(-1)
    assert robots_counted.max() <= 4 and robots_counted[5:].min() >= 1
    all_lost, held, _ = run(CommConfig(drop=1.0))
    assert not all_lost.any() and not held.any()


def test_silent_robots_are_missing_from_the_matrix_and_keep_the_last_matrix_they_got():
    _, held, env = run(CommConfig(offline=[1, 3]))
    assert held[-1, :, :100].sum(-1).tolist() == [2.0] * 6  # only robots 0 and 2 are in it
    obs = env.observe()[..., ISM_SLICE]
    assert not obs[:, [1, 3]].any() and obs[:, [0, 2]].any()  # they never received one


def test_a_lost_broadcast_leaves_a_robot_with_its_last_matrix():
    _, _, env = run(CommConfig(broadcast_drop=0.5), steps=5)
    hub = env.hub
    before = hub.received.copy()
    got = np.array([[True, False, True, False]] * 6)
    w = env.world
    seen = {"packages": np.zeros((6, 4, 25), bool), "trash": np.zeros((6, 4, 10), bool)}
    hub.tick(
        w.pos + 3.0,
        w.angle,
        seen,
        {"packages": w.packages.pos, "trash": w.trash.pos},
        sent=np.ones((6, 4), bool),
        got=got,
    )
    np.testing.assert_array_equal(hub.received[:, [1, 3]], before[:, [1, 3]])
    np.testing.assert_array_equal(hub.received[:, 0], hub.matrix)


def test_uploads_older_than_max_age_are_forgotten():
    _, held, env = run(CommConfig(drop=0.8, max_age=2), steps=40)
    age = env.hub.clock - 1 - env.hub.held["time"]
    assert (age[env.hub.valid] <= 2).all() and (~env.hub.valid).any()
    assert held[:, :, :100].sum(-1).min() < 4  # some robots were forgotten


def _one_world_hub():
    return Hub(
        CommConfig(drop=0.5),
        ISMConfig(),
        floor=100.0,
        sensing=20.0,
        n_envs=1,
        n_robots=2,
        n_packages=1,
        n_trash=0,
        seed=0,
    )


def _tick(hub, robots, headings, seen_package, package_at, sent):
    return hub.tick(
        np.array([robots], float),
        np.array([headings], float),
        {"packages": np.array([[[s] for s in seen_package]]), "trash": np.zeros((1, 2, 0), bool)},
        {"packages": np.array([[package_at]], float), "trash": np.zeros((1, 0, 2))},
        sent=np.array([sent]),
        got=np.ones((1, 2), bool),
    )


def test_the_newer_upload_wins_for_what_it_saw():
    # t=0: robot 0 sees the package at (5, 5); robot 1, far away, does not
    hub = _one_world_hub()
    _tick(hub, [(0, 0), (-40, -40)], [0, 0], [True, False], (5, 5), [True, True])
    assert hub.matrix[0, 1].sum() == 1 and hub.matrix[0, 1, 5, 5] == 1
    # t=1: robot 0's upload is lost; the package was taken and is elsewhere; robot 1 now
    # stands where it can see (5, 5) and reports nothing there: the old report is dropped
    _tick(hub, [(0, 0), (2, 2)], [0, 0], [False, False], (-30, 30), [False, True])
    assert hub.matrix[0, 1].sum() == 0
    # the same, but robot 1 looks elsewhere: the hub still believes robot 0's older report
    hub = _one_world_hub()
    _tick(hub, [(0, 0), (-40, -40)], [0, 0], [True, False], (5, 5), [True, True])
    _tick(hub, [(0, 0), (-30, -40)], [0, 0], [False, False], (-30, 30), [False, True])
    assert hub.matrix[0, 1, 5, 5] == 1


def test_an_item_two_robots_report_counts_once_at_its_newest_place():
    hub = _one_world_hub()
    _tick(hub, [(0, 0), (10, 10)], [0, 0], [True, True], (5, 5), [True, True])
    assert hub.matrix[0, 1].sum() == 1
    # robot 1's upload is lost; robot 0 sees the package at a new place: one package, there
    _tick(hub, [(20, 20), (10, 10)], [0, 0], [True, False], (25, 25), [True, False])
    assert hub.matrix[0, 1].sum() == 1 and hub.matrix[0, 1, 7, 7] == 1


def test_the_network_is_seeded():
    lossy = CommConfig(drop=0.5, broadcast_drop=0.3)
    a, held_a, _ = run(lossy, steps=10)
    b, held_b, _ = run(lossy, steps=10)
    np.testing.assert_array_equal(a, b)
    np.testing.assert_array_equal(held_a, held_b)
    # and the losses are drawn from that seed: the same worlds and actions over a network
    # seeded otherwise lose other messages (a hub that drew nothing would match)
    c, held_c, _ = run(lossy, steps=10, hub_seed=12345)
    assert not np.array_equal(a, c) and not np.array_equal(held_a, held_c)


@pytest.mark.parametrize(
    "override,needle",
    [
        ({"comm.drop": 1.5}, "comm.drop"),
        ({"comm.drop": -0.1}, "comm.drop"),
        ({"comm.delay": -1}, "comm.delay"),
        ({"comm.broadcast_drop": 2}, "comm.broadcast_drop"),
        ({"comm.offline": [7]}, "robot 7"),
        ({"comm.offline": [-1]}, "0..N-1"),
        ({"comm.offline": [1, 1]}, "twice"),
        ({"comm.max_age": -3}, "comm.max_age"),
        ({"comm.jitter": 1}, "comm.jitter"),
    ],
)
def test_bad_network_values_are_refused_clearly(override, needle):
    with pytest.raises(ConfigError, match=needle):
        load_experiment(None, overrides=override)


def test_a_live_change_to_an_impossible_network_changes_nothing():
    _, _, env = run(CommConfig(drop=0.25), steps=3, n_envs=1)
    hub = env.hub
    with pytest.raises(UserError, match="robot 6"):
        env.set_comm(CommConfig(offline=[6]))
    assert env.hub is hub and env.comm.drop == 0.25
    with pytest.raises(UserError, match="offline"):
        BatchEnv(WorldConfig(), ISMConfig(), n_envs=1, n_robots=4, comm=CommConfig(offline=[2])).set_team_size(2)


def test_removing_a_robot_keeps_the_offline_marks_on_the_same_robots():
    # robots 1 and 3 are silent; robot 0 leaves (the dashboard's remove tool): the silent
    # ones are now robots 0 and 2, and the hub, sized for the new team, goes on
    env = BatchEnv(WorldConfig(), ISMConfig(), n_envs=1, n_robots=4, seed=0, comm=CommConfig(offline=[1, 3]))
    env.reset()
    gone = env.remove_nearest(0, env.world.pos[0, 0])
    assert gone == ("robot", 0) and env.comm.offline == [0, 2] and env.hub.N == 3
    env.step(np.zeros((1, 3, 4), np.int64))
    env.remove_robot(0, 2)  # a silent robot leaves: its mark too
    assert env.comm.offline == [0] and env.hub.N == 2
    env.step(np.zeros((1, 2, 4), np.int64))
