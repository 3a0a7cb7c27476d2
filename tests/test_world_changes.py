"""Issue 30, point 3: a world whose layout changes with its clock. The physics, the local
grid, the lines of sight and the ISM all see the world as it is at each decision: a
closed door stops a robot and the view, a moved wall stands where it moved to, the
matrix counts what the density says; a switch to another layout ends the episodes; the
same seed gives the same run."""

import hashlib
import textwrap

import numpy as np
import pytest

from ism_lab.config import load_experiment
from ism_lab.env import BatchEnv
from ism_lab.layouts import load_layout

FORWARD = np.array([1, 0, 0, 0])
STILL = np.array([0, 0, 0, 0])

GATE = """\
name: gate
walls:
  - [[-50, 0], [-5, 0]]
  - [[-5, 0], [5, 0]]   # the door: closed for the first 30 decisions
  - [[5, 0], [50, 0]]
changes:
  doors: [{wall: 1, closed: [[0, 30]]}]
"""

SLIDER = """\
name: slider
walls:
  - [[-20, -20], [-20, 20]]
changes:
  moving_walls: [{wall: 0, to: [[0, -20], [0, 20]], moved: [[5, 40]]}]
"""


def env_for(tmp_path, text, *, mode="global", n_robots=1, n_envs=1, seed=0, **world):
    path = tmp_path / "layout.yaml"
    path.write_text(textwrap.dedent(text))
    overrides = {"world.n_packages": 0, "world.n_trash": 0, **{f"world.{k}": v for k, v in world.items()}}
    cfg = load_experiment("static_configs/experiments/default.yaml", overrides=overrides)
    env = BatchEnv(cfg.world, cfg.ism, layout=str(path), mode=mode, n_envs=n_envs, n_robots=n_robots, seed=seed)
    env.reset()
    return env


def run(env, action, decisions):
    out = None
    for _ in range(decisions):
        out = env.step(np.broadcast_to(action, (env.n_envs, env.n_robots, 4)).copy())
    return out


def test_a_closed_door_blocks_motion_and_an_open_one_lets_the_robot_through(tmp_path):
    env = env_for(tmp_path, GATE)
    env.place_robot(0, 0, (0.0, -8.0), heading=np.pi / 2)  # below the door, facing it
    highest = -np.inf
    while env.clock < 29:
        run(env, FORWARD, 1)
        highest = max(highest, env.world.pos[0, 0, 1])
    assert highest < -1.4  # pressed against the closed door (its face at -0.5, the robot 1 deep)
    assert len(env.snapshot()["walls"]) == 4 + 3
    run(env, FORWARD, 8)  # the door opened at decision 30
    assert len(env.snapshot()["walls"]) == 4 + 2
    assert env.world.pos[0, 0, 1] > 5.0


def test_a_wall_that_moves_blocks_where_it_stands_now(tmp_path):
    env = env_for(tmp_path, SLIDER)
    env.place_robot(0, 0, (-8.0, 0.0), heading=0.0)  # facing +x, where the wall moves to at 5
    run(env, STILL, 5)
    furthest = -np.inf
    while env.clock < 39:
        run(env, FORWARD, 1)
        furthest = max(furthest, env.world.pos[0, 0, 0])
    assert furthest < -1.4
    run(env, FORWARD, 6)  # back at x = -20, behind the robot, from decision 40
    assert env.world.pos[0, 0, 0] > 5.0
    # pymunk's walls are the walls of the snapshot: one interior segment, at x = -20 again
    seg = env.world.physics._walls[0][-1]
    assert seg.a.x == seg.b.x == pytest.approx(-20.0 + env.world.physics.offsets[0, 0])


def test_a_wall_that_lands_on_a_robot_or_an_item_pushes_it_aside(tmp_path):
    env = env_for(tmp_path, SLIDER)
    env.place_robot(0, 0, (0.3, 2.0), heading=0.7)  # where the wall arrives at decision 5
    env.place_item(0, "package", (-0.2, -6.0))
    run(env, STILL, 5)
    x = env.world.pos[0, 0, 0]
    assert abs(x) >= env.world.robot_radius + 0.5  # clear of the wall, on the near side
    assert x > 0
    package = env.world.packages.pos[0, env.world.packages.alive[0]][0]
    assert abs(package[0]) >= 0.75 + 0.5 and package[1] == pytest.approx(-6.0, abs=0.3)
    run(env, STILL, 20)  # and the physics goes on from there, robot out of the wall
    assert abs(env.world.pos[0, 0, 0]) >= 1.0 + 0.5 - 0.05


@pytest.mark.parametrize("occlusion", [True, False])
def test_a_robot_behind_a_closed_door_sees_through_it_only_once_it_opens(tmp_path, occlusion):
    env = env_for(tmp_path, GATE, **{"sensing.occlusion": occlusion})
    env.place_robot(0, 0, (0.0, -4.0), heading=np.pi / 2)
    env.place_item(0, "package", (0.0, 4.0))
    grid = env.sensor.shape
    C = grid[1] * grid[2]

    def look():
        obs = env.observe()[0, 0]
        return bool(env.seen["packages"][0, 0].any()), obs[2 * C : 3 * C].sum(), obs[4 * C : 5 * C].sum()

    seen_closed, packages_closed, walls_closed = look()
    run(env, STILL, 30)
    seen_open, packages_open, walls_open = look()
    assert seen_open and packages_open == 1
    assert walls_closed > walls_open  # the door is in the wall channel while closed
    if occlusion:
        assert not seen_closed and packages_closed == 0  # the door hides it
    else:
        assert seen_closed  # walls do not block sensing unless occlusion is on (SPEC 5)
    # ISM-Shared counts what the robots observe: the package only once the door opens
    shared = env_for(tmp_path, GATE, mode="shared", **{"sensing.occlusion": True})
    shared.place_robot(0, 0, (0.0, -4.0), heading=np.pi / 2)
    shared.place_item(0, "package", (0.0, 4.0))
    assert shared.ism("shared")[0, 1].sum() == 0
    run(shared, STILL, 30)
    assert shared.ism("shared")[0, 1].sum() == 1


def test_the_ism_counts_follow_the_density(tmp_path):
    text = """\
    name: busy
    walls: []
    changes:
      density:
        steps: [{at: 0, packages: 5, trash: 2}, {at: 10, packages: 40, trash: 0}, {at: 20, trash: 7}]
        period: 30
    """
    for mode in ("global", "shared"):
        env = env_for(tmp_path, text, mode=mode, n_robots=4, n_envs=3)
        assert env.world.packages.pos.shape[1] == 40  # slots for the most at once: no array changes size
        counts = []
        for _ in range(35):
            env.step(np.zeros((3, 4, 4), dtype=np.int64))
            w = env.world
            counts.append((env.clock, int(w.packages.active[0].sum()), int(w.trash.active[0].sum())))
            ism = env.ism("global")
            assert (ism[:, 1].sum(axis=(1, 2)) == w.packages.active.sum(axis=1)).all()
            assert (ism[:, 2].sum(axis=(1, 2)) == w.trash.active.sum(axis=1)).all()
            seen = env.ism("shared")
            assert (seen[:, 1].sum(axis=(1, 2)) <= w.packages.active.sum(axis=1)).all()
        by_clock = {c: (p, t) for c, p, t in counts}
        assert by_clock[9] == (5, 2) and by_clock[10] == (40, 0) and by_clock[25] == (40, 7)
        assert by_clock[30] == (5, 2)  # the pattern repeats every 30
        obs = env.observe()
        layout = env.obs_layout
        start = int(np.prod(layout["grid"])) + layout["own"]
        if mode == "global":  # the matrix the robots receive counts the world now
            ism_part = obs[0, 0, start:].reshape(layout["ism"])
            assert ism_part[1].sum() == env.world.packages.active[0].sum()


def test_a_switch_ends_every_episode_and_the_world_becomes_the_other_layout(tmp_path):
    env = env_for(
        tmp_path, "name: first\nwalls: []\nchanges:\n  switches: [{at: 20, layout: office}]\n", n_robots=3, n_envs=2
    )
    _, _, done, info = run(env, STILL, 19)
    assert not done.any() and env.layout.name == "first"
    _, _, done, info = run(env, STILL, 1)
    assert done.all() and info["final_obs"].shape[:2] == (2, 3)
    assert (info["episodes"]["length"] == 20).all()
    office = load_layout("office")
    assert env.layout.name == "office" and np.array_equal(env.snapshot(1)["walls"], office.walls)
    assert office.is_free(env.world.pos.reshape(-1, 2), 1.0).all()  # re-placed in the office
    assert env.world.t.tolist() == [0, 0] and env.world.next_change is None
    _, _, done, _ = run(env, STILL, 5)
    assert not done.any()


def fingerprint(env, steps, seed=3):
    rng = np.random.default_rng(seed)
    h = hashlib.sha256()
    for _ in range(steps):
        a = rng.integers(0, env.action_nvec, size=(env.n_envs, env.n_robots, 4))
        obs, rew, done, _ = env.step(a)
        h.update(obs.tobytes())
        h.update(rew.tobytes())
        h.update(env.snapshot(0)["walls"].tobytes())
    return h.hexdigest()


def test_the_same_seed_gives_the_same_changing_run(tmp_path):
    cfg = load_experiment("static_configs/experiments/default.yaml")

    def office_doors(seed):
        return BatchEnv(cfg.world, cfg.ism, layout="office_doors", mode="shared", n_envs=2, n_robots=4, seed=seed)

    assert fingerprint(office_doors(1), 520) == fingerprint(office_doors(1), 520)  # across a door closing and opening
    assert fingerprint(office_doors(1), 300) != fingerprint(office_doors(2), 300)
    everything = (
        GATE.replace("closed: [[0, 30]]", "closed: [[0, 30]], period: 50")
        + "  density:\n    steps: [{at: 0, packages: 10, trash: 3}, {at: 25, packages: 3, trash: 9}]\n    period: 40\n"
    )
    a = env_for(tmp_path, everything, mode="shared", n_robots=3, n_envs=2, seed=5)
    b = env_for(tmp_path, everything, mode="shared", n_robots=3, n_envs=2, seed=5)
    assert fingerprint(a, 130) == fingerprint(b, 130)


def test_a_fixed_layout_never_looks_at_the_clock():
    cfg = load_experiment("static_configs/experiments/default.yaml")
    env = BatchEnv(cfg.world, cfg.ism, layout="office", n_envs=2, n_robots=2, seed=0)
    run(env, STILL, 3)
    assert env.world.next_change is None and env.clock == 3


def test_a_world_set_to_a_later_clock_stands_as_the_layout_says_then():
    cfg = load_experiment("static_configs/experiments/default.yaml")
    env = BatchEnv(cfg.world, cfg.ism, layout="office_doors", n_envs=2, n_robots=3, seed=0)
    env.reset()
    env.set_clock(3260)  # a resumed run: the north-west door is closed over 250..499 of each 1000
    assert env.clock == 3260 and len(env.snapshot()["walls"]) == 12
    assert env.world.layout.is_free(env.world.pos.reshape(-1, 2), env.world.robot_radius).all()
    run(env, STILL, 240)
    assert len(env.snapshot()["walls"]) == 11 and env.world.next_change == 3750


def test_a_closed_door_stops_the_laser_and_an_open_one_lets_it_clean(tmp_path):
    env = env_for(tmp_path, GATE)
    fire = np.array([0, 0, 0, 1])
    env.place_robot(0, 0, (0.0, -6.0), heading=np.pi / 2)
    env.place_item(0, "trash", (0.0, 6.0))
    _, _, _, info = run(env, fire, 1)
    assert info["trash_cleaned"].sum() == 0
    assert env.world.robots.laser_length[0, 0] < 6.0  # the beam ends at the door
    run(env, STILL, 30 - env.clock)  # the first 30 decisions see it closed
    env.place_robot(0, 0, (0.0, -6.0), heading=np.pi / 2)
    _, _, _, info = run(env, fire, 1)  # the 31st: open
    assert info["trash_cleaned"].sum() == 1
