"""Issue 30, point 3 (and its bad input, point 5): layouts that change with the world's
clock, as data. The format is read and refused here; what the world does with it is
tests/test_world_changes.py."""

import json
import textwrap

import numpy as np
import pytest
import yaml
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from ism_lab.config import load_experiment
from ism_lab.env import BatchEnv
from ism_lab.errors import ConfigError
from ism_lab.layouts import available_layouts, load_layout

FLOOR_SPLIT = """\
name: split
walls:
  - [[-50, 0], [-10, 0]]
  - [[-5, 0], [5, 0]]
  - [[10, 0], [50, 0]]
  - [[20, 20], [20, 40]]
"""


def write(tmp_path, text, name="layout.yaml"):
    path = tmp_path / name
    path.write_text(textwrap.dedent(text))
    return path


def refused(tmp_path, changes: str) -> str:
    path = write(tmp_path, FLOOR_SPLIT + "changes:\n" + textwrap.indent(textwrap.dedent(changes), "  "))
    with pytest.raises(ConfigError) as exc:
        load_layout(path)
    return str(exc.value)


def test_office_doors_is_a_layout_by_name_for_train_and_the_dashboard():
    assert "office_doors" in available_layouts()  # what the dashboard's Layout dropdown offers
    cfg = load_experiment("static_configs/experiments/default.yaml", overrides={"layout": "office_doors"})
    assert cfg.layout == "office_doors"
    office, doors = load_layout("office"), load_layout("office_doors")
    assert doors.at(0).interior.shape == office.interior.shape  # both doors open: the office's walls
    closed = doors.at(300)  # the north-west door is closed over decisions 250..499 of each 1000
    assert len(closed.interior) == len(office.interior) + 1
    assert doors.at(1300) is closed and doors.at(600) is doors.at(0)  # one object per state, periodic


def test_a_door_on_a_stretch_of_a_wall_cuts_that_stretch_out(tmp_path):
    path = write(
        tmp_path,
        FLOOR_SPLIT + "changes:\n  doors:\n    - {wall: 0, segment: [[-30, 0], [-20, 0]], closed: [[10, 20]]}\n",
    )
    layout = load_layout(path)
    open_walls = layout.at(0).interior
    assert [-20, 0] in open_walls[:, 0].tolist() and [-30, 0] in open_walls[:, 1].tolist()  # the gap
    closed = layout.at(15).interior
    assert len(closed) == len(open_walls) + 1
    assert layout.changes.next_change(0) == 10 and layout.changes.next_change(10) == 20
    assert layout.changes.next_change(20) is None  # no period: closed once


def test_a_moving_wall_the_density_and_a_switch_follow_the_clock(tmp_path):
    path = write(
        tmp_path,
        FLOOR_SPLIT
        + """\
changes:
  moving_walls:
    - {wall: 3, to: [[30, 20], [30, 40]], moved: [[5, 10]], period: 20}
  density:
    steps: [{at: 0, packages: 4, trash: 2}, {at: 7, packages: 30}]
  switches: [{at: 100, layout: office}]
""",
    )
    layout = load_layout(path)
    assert layout.at(6).interior[3].tolist() == [[30, 20], [30, 40]]
    assert layout.at(12).interior[3].tolist() == [[20, 20], [20, 40]]
    assert layout.at(26).interior[3].tolist() == [[30, 20], [30, 40]]  # back and forth every 20
    assert layout.changes.density_at(3) == (4, 2) and layout.changes.density_at(8) == (30, 2)
    assert layout.changes.switch_at(99) is None and layout.changes.switch_at(100).name == "office"
    assert layout.changes.next_change(12) == 25


def test_a_periodic_density_that_starts_late_goes_back_to_the_config_each_period(tmp_path):
    path = write(tmp_path, FLOOR_SPLIT + "changes:\n  density: {steps: [{at: 10, packages: 3}], period: 30}\n")
    changes = load_layout(path).changes
    assert changes.density_at(5) == (None, None) and changes.density_at(12) == (3, None)
    assert changes.density_at(31) == (None, None)  # the world config's count again
    assert changes.next_change(12) == 30 and changes.next_change(30) == 40


@pytest.mark.parametrize(
    "changes, words",
    [
        (
            "doors: [{wall: 9, closed: [[0, 10]]}]",
            "changes.doors.0.wall: there is no wall 9 (the layout has walls 0..3)",
        ),
        (
            "doors: [{wall: 0, segment: [[-30, 1], [-20, 1]], closed: [[0, 10]]}]",
            "changes.doors.0.segment [[-30, 1], [-20, 1]] is not a stretch of wall 0",
        ),
        (
            "doors: [{wall: 0, closed: [[0, 10]]}, {wall: 0, segment: [[-30, 0], [-20, 0]], closed: [[5, 9]]}]",
            "changes.doors.1 and changes.doors.0 share a stretch of wall 0",
        ),
        (
            "moving_walls: [{wall: 3, to: [[20, 20], [20, 60]], moved: [[0, 5]]}]",
            "changes.moving_walls.0.to [[20, 20], [20, 60]] lies off the floor",
        ),
        (
            "moving_walls: [{wall: 3, to: [[-40, 0.2], [-10, 0.2]], moved: [[0, 5]]}]",
            "lies inside wall 0 [[-50, 0], [-10, 0]]",
        ),
        (
            "moving_walls: [{wall: 7, to: [[0, 20], [0, 30]], moved: [[0, 5]]}]",
            "changes.moving_walls.0.wall: there is no wall 7",
        ),
        ("switches: [{at: 10, layout: no_such_room}]", "changes.switches.0.layout: unknown layout 'no_such_room'"),
        ("switches: [{at: 10, layout: rooms/none.yaml}]", "changes.switches.0.layout: layout file not found"),
        ("doors: [{wall: 1, closed: [[10, 5]]}]", "is not an interval of decisions"),
        ("doors: [{wall: 1, closed: [[0, 30]], period: 20}]", "reaches past the period (20)"),
        ("doors: [{wall: 1, closed: [[0, 10]], when: 3}]", "changes.doors.0.when: unknown key"),
        ("density: {steps: [{at: 5, packages: 3}, {at: 5, trash: 1}]}", "steps must come in order of `at`"),
        ("density: {steps: [{at: 0, packages: 5000}]}", "changes.density.steps.0.packages"),
        ("lights: []", "changes.lights: unknown key"),
    ],
)
def test_bad_changes_are_refused_naming_the_field(tmp_path, changes, words):
    message = refused(tmp_path, changes)
    assert words in message
    assert "layout.yaml" in message  # the file it is in


def test_a_layout_switched_to_may_not_switch_on_itself(tmp_path):
    write(
        tmp_path,
        FLOOR_SPLIT.replace("split", "second") + "changes:\n  switches: [{at: 5, layout: office}]\n",
        "second.yaml",
    )
    message = refused(tmp_path, "switches: [{at: 10, layout: second.yaml}]")
    assert "switches layouts itself" in message


def test_a_door_may_shut_a_room_but_with_every_door_open_all_is_reachable(tmp_path):
    # a door that fills the only gap: while closed the floor is cut in two, which is allowed
    shut = "name: shut\nwalls:\n  - [[-50, 0], [-5, 0]]\n  - [[-5, 0], [5, 0]]\n  - [[5, 0], [50, 0]]\n"
    ok = write(tmp_path, shut + "changes:\n  doors: [{wall: 1, closed: [[0, 10]]}]\n", "shut.yaml")
    assert len(load_layout(ok).at(0).interior) == 3 and len(load_layout(ok).at(20).interior) == 2
    # a floor cut in two by walls that no door opens: refused, whatever the doors do
    cut = "name: cut\nwalls:\n  - [[-50, 0], [50, 0]]\n  - [[20, 20], [20, 40]]\n"
    bad = write(tmp_path, cut + "changes:\n  doors: [{wall: 1, closed: [[0, 10]]}]\n", "cut.yaml")
    with pytest.raises(ConfigError, match="cut off an area a robot cannot reach"):
        load_layout(bad)


def test_a_fixed_layout_has_no_changes_and_is_its_own_state():
    office = load_layout("office")
    assert office.changes is None and office.at(12345) is office
    assert np.array_equal(office.walls, load_layout("office").walls)


def test_train_takes_office_doors_by_name(tmp_path, monkeypatch):
    from ism_lab.cli import main
    from ism_lab.rl.runs import RunDir

    monkeypatch.chdir(tmp_path)
    flags = ["--set", "ppo.n_envs=2", "--set", "ppo.buffer_size=256", "--set", "ppo.batch_size=128"]
    # 2 worlds of 2 robots: 1280 steps are 320 decisions, past the door closing at 250
    args = ["train", "--layout", "office_doors", "--robots", "2", "--steps", "1280", *flags, "--quiet"]
    assert main([*args, "--run-dir", "doors"]) == 0
    assert RunDir("doors").read_config()["layout"] == "office_doors"


# mostly sound intervals, in order, now and then a bad one (from -1)
interval = st.tuples(st.integers(-1, 40), st.integers(1, 15)).map(lambda t: [t[0], t[0] + t[1]])
pair = st.tuples(st.integers(-1, 20), st.integers(1, 10), st.integers(0, 10), st.integers(1, 10)).map(
    lambda t: [[t[0], t[0] + t[1]], [t[0] + t[1] + t[2], t[0] + t[1] + t[2] + t[3]]]
)
intervals = st.one_of(interval.map(lambda i: [i]), pair)
door = st.fixed_dictionaries(
    {"wall": st.integers(0, 4), "closed": intervals},
    optional={
        "period": st.integers(50, 90),
        "segment": st.tuples(st.tuples(st.integers(-50, 50), st.just(0)), st.tuples(st.integers(-50, 50), st.just(0))),
    },
)
mover = st.fixed_dictionaries(
    {
        "wall": st.integers(0, 4),
        "to": st.tuples(
            st.tuples(st.integers(-55, 55), st.integers(-55, 55)), st.tuples(st.integers(-55, 55), st.integers(-55, 55))
        ),
        "moved": intervals,
    },
    optional={"period": st.integers(50, 90)},
)


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(doors=st.lists(door, max_size=2), movers=st.lists(mover, max_size=1))
def test_any_changes_load_and_run_or_are_refused_naming_the_field(tmp_path_factory, doors, movers):
    f = tmp_path_factory.mktemp("changes") / "fuzz.yaml"
    data = yaml.safe_load(FLOOR_SPLIT)
    data["changes"] = {"doors": doors, "moving_walls": [{**m, "to": [list(p) for p in m["to"]]} for m in movers]}
    f.write_text(json.dumps(data, default=list))
    try:
        layout = load_layout(f)
    except ConfigError as exc:
        assert "changes." in str(exc) or ": the walls cut off" in str(exc), str(exc)
        return
    cfg = load_experiment("static_configs/experiments/default.yaml")
    env = BatchEnv(cfg.world, cfg.ism, layout=str(f), mode="shared", n_envs=1, n_robots=3, seed=0)
    env.reset()
    rng = np.random.default_rng(0)
    for _ in range(70):  # across every change the intervals can hold
        env.step(rng.integers(0, env.action_nvec, size=(1, 3, 4)))
        assert np.array_equal(env.snapshot()["walls"], layout.at(env.clock).walls)
