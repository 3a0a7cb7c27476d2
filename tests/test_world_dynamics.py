"""FoodCollector's movement (SPEC section 3) on real pymunk physics: top speeds, firing
and freezing, walls that hold at full speed, and touching tested over the whole decision."""

import json

import numpy as np
import pytest

from ism_lab.config import WorldConfig, load_experiment

from conftest import FIRE, FORWARD, NONE, act, staged_env

DIAGONAL = np.array([1, 1, 0, 0])  # forward + strafe right
FORWARD_FIRE = np.array([1, 0, 0, 1])


def speeds(env, action, decisions):
    out = []
    for _ in range(decisions):
        env.step(act(env, action))
        out.append(float(np.linalg.norm(env.world.vel[0, 0])))
    return out


def test_top_speed_is_about_33_straight_47_diagonally_and_under_6_while_firing():
    # from the south-west corner towards the north-east: 25 decisions (2.5 s) of open floor
    straight = speeds(staged_env([(-44.0, -44.0, np.pi / 4)]), FORWARD, 25)
    assert 31.0 <= max(straight) <= 35.0
    assert straight[4] < 27.0 < straight[14]  # reached in about 1.5 s, not at once
    diagonal = speeds(staged_env([(-44.0, -44.0, np.pi / 2)]), DIAGONAL, 25)  # moves along +x +y
    assert 45.0 <= max(diagonal) <= 49.0
    firing = speeds(staged_env([(-44.0, -44.0, np.pi / 4)]), FORWARD_FIRE, 25)
    assert max(firing) < 6.0 and firing[-1] > 3.0


def test_firing_nearly_stops_a_fast_robot():
    env = staged_env([(-44.0, -44.0, np.pi / 4)])
    fast = speeds(env, FORWARD, 15)[-1]
    after = speeds(env, FORWARD_FIRE, 3)
    assert fast > 25.0 and after[-1] < 6.0  # 0.75 per physics step: x 0.24 per decision


def test_every_movement_factor_is_a_world_config_value():
    for overrides in (
        {},
        {"accel": 1.0},
        {"drag": 2.0},
        {"slowdown_factor": 0.9},
        {"slowdown_factor": 1.0, "max_speed": 12.0},
    ):
        cfg = WorldConfig(**overrides)
        top = max(speeds(staged_env([(-44.0, -44.0, np.pi / 4)], **overrides), FORWARD, 25))
        assert abs(top - cfg.top_speed) < 0.02 * cfg.top_speed, (overrides, top, cfg.top_speed)
    assert abs(WorldConfig().top_speed - 33.28) < 0.01


def test_a_frozen_robot_gets_no_push_and_coasts_under_drag():
    # robot 1 runs north across robot 0's beam and is frozen at speed; it slides on, slower
    # every decision, whatever it is told to do
    env = staged_env([(-40.0, -30.0, 0.0), (-30.0, -44.0, np.pi / 2)])
    while not env.snapshot()["frozen"][1]:
        env.step(act(env, FIRE, FORWARD))
        assert env.world.pos[0, 1, 1] < -25.0, "robot 1 ran past the beam unshot"
    heading = env.snapshot()["headings"][1]
    v = [np.linalg.norm(env.world.vel[0, 1])]
    for _ in range(10):
        env.step(act(env, NONE, np.array([1, 1, 1, 1])))  # pushes, turns and fires: all ignored
        v.append(np.linalg.norm(env.world.vel[0, 1]))
    assert v[0] > 10.0 and v[-1] > 1.0  # it coasts on, no dead stop
    assert all(b < a for a, b in zip(v, v[1:]))  # slower every decision: no push
    assert np.isclose(env.snapshot()["headings"][1], heading)
    assert not env.snapshot()["lasers"][1]


def test_the_old_slow_world_is_one_config_file_away():
    cfg = load_experiment("static_configs/experiments/slow_robots.yaml")
    assert cfg.world.top_speed == 5.0 and cfg.world.laser.radius == 1.0
    top = max(
        speeds(
            staged_env(
                [(-44.0, -44.0, np.pi / 4)], **cfg.world.model_dump(exclude={"n_robots", "n_packages", "n_trash"})
            ),
            FORWARD,
            25,
        )
    )
    assert 4.5 <= top <= 5.0 + 1e-9


# ----------------------------------------------------------------------------- walls at speed


def _wall_layout(tmp_path, walls, thickness=1.0):
    f = tmp_path / "walls.yaml"
    f.write_text(json.dumps({"name": "walls", "thickness": thickness, "walls": walls}))
    return str(f)


def _overlap(pos, heading, a, b, half_thickness, h=1.0):
    """How far the robot's square reaches into the wall a-b, measured while the robot is
    beside the wall's middle (where the deepest point is a corner of the square), and the
    side of the wall its centre is on."""
    a, b = np.asarray(a, float), np.asarray(b, float)
    u = (b - a) / np.linalg.norm(b - a)
    normal = np.array([-u[1], u[0]])
    c, s = np.cos(heading), np.sin(heading)
    corners = pos + np.array([[c * x - s * y, s * x + c * y] for x in (-h, h) for y in (-h, h)])
    side = np.sign((pos - a) @ normal)
    depth = half_thickness - ((corners - a) @ normal) * side
    return float(depth.max()), side


@pytest.mark.parametrize("thickness", [1.0, 0.2])
def test_walls_hold_robots_at_full_speed_whatever_the_heading(tmp_path, thickness):
    """Each physics step is one decision here (physics_steps_per_decision=1), so the pose
    is checked after every step. Straight and diagonal runs at many headings into a
    100-unit interior wall at 60 degrees to the x axis: never deeper than a hair, never
    through."""
    a, b = np.array([-25.0, -43.3]), np.array([25.0, 43.3])
    layout = _wall_layout(tmp_path, [[a.tolist(), b.tolist()]], thickness)
    u = (b - a) / np.linalg.norm(b - a)
    toward = np.array([u[1], -u[0]])  # from the start point to the wall
    start = -toward * 16.0
    worst, runs = 0.0, 0
    for offset in np.radians([-60, -40, -20, 0, 20, 40, 60]):
        for action, aim in ((FORWARD, 0.0), (DIAGONAL, np.pi / 4)):
            heading = np.arctan2(toward[1], toward[0]) + offset + aim
            env = staged_env([(start[0], start[1], heading)], layout=layout, physics_steps_per_decision=1)
            _, start_side = _overlap(env.world.pos[0, 0], heading, a, b, thickness / 2)
            fastest = 0.0
            for _ in range(70):
                env.step(act(env, action))
                w = env.world
                depth, side = _overlap(w.pos[0, 0], w.angle[0, 0], a, b, thickness / 2)
                assert side == start_side, "the robot went through the wall"
                assert abs((w.pos[0, 0] - a) @ u / 100.0 - 0.5) < 0.48  # not past its ends
                worst = max(worst, depth)
                fastest = max(fastest, float(np.linalg.norm(w.vel[0, 0])))
            runs += 1
            if offset == 0.0:
                assert fastest > (25.0 if action is FORWARD else 35.0)  # it hit the wall at speed
    assert runs == 14 and worst <= 0.03, f"a robot reached {worst:.3f} units into a wall"


def test_a_robot_pressed_against_a_wall_shows_no_speed_into_it_and_slides_along_it():
    env = staged_env([(40.0, -30.0, 0.0)])  # facing the east wall
    for _ in range(30):
        env.step(act(env, FORWARD))
    assert abs(env.world.vel[0, 0, 0]) < 0.5
    assert 48.4 < env.world.pos[0, 0, 0] <= 48.5 + 0.03
    for _ in range(10):
        env.step(act(env, np.array([1, 2, 0, 0])))  # forward + strafe left: slides north
    assert env.world.vel[0, 0, 1] > 20.0 and env.world.pos[0, 0, 0] <= 48.5 + 0.03


# ----------------------------------------------------------------------------- nothing skipped


def _run_past(items, action=FORWARD, heading=0.0, start=(-45.0, 0.0), decisions=30, kind="package"):
    env = staged_env([(start[0], start[1], heading)], respawn_delay=1e6)  # what it takes stays away
    # let it reach top speed first, then lay the items in its way, as a dashboard click would
    for _ in range(12):
        env.step(act(env, action))
    for p in items:
        env.place_item(0, kind, p)
    total = 0.0
    for _ in range(decisions):
        _, r, _, _ = env.step(act(env, action))
        total += r[0, 0]
    return env, total


def test_a_robot_at_top_speed_collects_every_item_just_inside_its_reach():
    # square half-side 1 + item radius 0.75: a package whose centre passes 1.70 from the
    # robot's centre line is touched, one at 1.80 is not; 14 of each, 2.9 units apart,
    # so most of them lie between where the robot is at two decisions' ends
    xs = np.arange(-2.0, 38.0, 2.9)
    inside = [(x, 1.70 * (-1) ** i) for i, x in enumerate(xs)]
    env, total = _run_past(inside)
    assert env.world.stats["packages"][0, 0] == len(xs) and np.isclose(total, 2.0 * len(xs))
    outside = [(x, 1.80 * (-1) ** i) for i, x in enumerate(xs)]
    env, total = _run_past(outside)
    assert env.world.stats["packages"][0, 0] == 0 and total == 0.0


def test_a_diagonal_run_at_47_units_per_second_misses_nothing_it_grazes():
    # heading +y, forward + strafe right: it moves along +x +y at 45 degrees to its sides;
    # its corners sweep a band 2 * (sqrt(2) + 0.75) wide for the items' centres
    reach = np.sqrt(2.0) + 0.75
    centre = np.array([-40.0, -40.0])
    along = np.array([1.0, 1.0]) / np.sqrt(2.0)
    across = np.array([-1.0, 1.0]) / np.sqrt(2.0)
    ts = np.arange(42.0, 100.0, 4.3)
    inside = [tuple(centre + t * along + (reach - 0.06) * across * (-1) ** i) for i, t in enumerate(ts)]
    env, _ = _run_past(inside, action=DIAGONAL, heading=np.pi / 2, start=tuple(centre), decisions=25, kind="trash")
    assert env.world.stats["trash_touched"][0, 0] == len(ts)
    outside = [tuple(centre + t * along + (reach + 0.06) * across * (-1) ** i) for i, t in enumerate(ts)]
    env, _ = _run_past(outside, action=DIAGONAL, heading=np.pi / 2, start=tuple(centre), decisions=25, kind="trash")
    assert env.world.stats["trash_touched"][0, 0] == 0


def test_when_two_robots_touch_one_package_in_a_decision_the_first_to_touch_it_gets_it():
    # Robot 0 runs east along y = 0, robot 1 west along y = 3; a package at y = 1.5 is in
    # reach of both. Robot 0 meets it in the decision's first physics step, robot 1 in its
    # fourth, and robot 1 ends the decision nearer to it.
    solo = staged_env([(-45.0, 0.0, 0.0)])
    for _ in range(12):
        solo.step(act(solo, FORWARD))
    run_up = solo.world.pos[0, 0, 0] + 45.0
    gap = 1.86 + 1.56 + 0.66 * 3.5  # package 1.86 ahead of robot 0, robot 1 beyond
    env = staged_env([(-45.0, 0.0, 0.0), (45.0 - (90.0 - 2 * run_up - gap), 3.0, np.pi)])
    for _ in range(12):
        env.step(act(env, FORWARD, FORWARD))
    a, b = env.world.pos[0, :, 0]
    assert abs((b - a) - gap) < 0.05
    env.place_item(0, "package", (a + 1.86, 1.5))
    _, r, _, _ = env.step(act(env, FORWARD, FORWARD))
    end = env.world.pos[0]
    assert abs(end[1, 0] - (a + 1.86)) < abs(end[0, 0] - (a + 1.86))  # robot 1 is nearer now
    assert r[0].tolist() == [2.0, 0.0]


# ----------------------------------------------------------------------------- the laser's sphere


def test_the_beam_is_a_sphere_of_radius_two():
    env = staged_env([(0.0, 0.0, 0.0)], trash=[(12.0, 2.6)])  # 2.6 < 2 + 0.75 beside the beam
    _, r, _, _ = env.step(act(env, FIRE))
    assert np.isclose(r[0, 0], 0.2)
    env = staged_env([(0.0, 0.0, 0.0)], trash=[(12.0, 2.9)])
    _, r, _, _ = env.step(act(env, FIRE))
    assert r[0, 0] == 0.0


def test_the_sphere_is_stopped_by_a_wall_its_centre_line_would_pass(tmp_path):
    # the beam's centre line passes 1.2 above the end of a wall; the trash lies behind the
    # wall, 2.2 below that line: within the sphere's reach, but the sphere meets the wall first
    layout = _wall_layout(tmp_path, [[[10.0, -20.0], [10.0, 0.0]]])
    env = staged_env([(-1.0, 1.2, 0.0)], trash=[(15.0, -1.0)], layout=layout)
    _, r, _, _ = env.step(act(env, FIRE))
    assert r[0, 0] == 0.0 and env.snapshot()["laser_lengths"][0] < 9.0
    env = staged_env([(-1.0, 1.2, 0.0)], trash=[(15.0, -1.0)])  # no wall: cleaned
    _, r, _, _ = env.step(act(env, FIRE))
    assert np.isclose(r[0, 0], 0.2)
