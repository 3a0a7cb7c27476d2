"""Property tests: whatever a user feeds the config, layout and env layers, the answer is
a result or one clear ConfigError/UserError, never another exception."""

import json
import re

import numpy as np
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from pydantic import ValidationError

from ism_lab.config import load_experiment
from ism_lab.errors import UserError
from ism_lab.ism import ism_global, ism_shared
from ism_lab.layouts import LayoutFile, load_layout

coord = st.floats(min_value=-70, max_value=70, allow_nan=False, allow_infinity=False)
point = st.tuples(coord, coord)
wall = st.tuples(point, point)
junk = st.one_of(
    st.none(), st.integers(-5, 5), st.floats(allow_nan=True), st.text(max_size=5), st.lists(st.integers(), max_size=3)
)


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(walls=st.lists(wall, max_size=4), thickness=st.one_of(st.floats(0.1, 3), junk))
def test_any_layout_file_loads_or_is_refused_clearly(tmp_path_factory, walls, thickness):
    f = tmp_path_factory.mktemp("layouts") / "fuzz.yaml"
    f.write_text(json.dumps({"name": "fuzz", "thickness": thickness, "walls": [list(map(list, w)) for w in walls]}))
    try:
        layout = load_layout(f)
    except UserError as exc:
        assert names_the_bad_key(str(exc), thickness, walls), str(exc)
        return
    assert np.all(np.abs(layout.interior) <= 50)


def names_the_bad_key(message: str, thickness, walls) -> bool:
    """A refused layout's message names what is wrong with it: `thickness` when that is
    not a number in (0, 10] (it is checked first), otherwise the wall(s) at fault by
    their place in `walls` (`wall 2 [[..]] lies outside the floor`, `walls 0 and 3 overlap`),
    or the walls together (`the walls cut off an area ...`)."""
    try:
        LayoutFile(name="fuzz", thickness=thickness)
    except ValidationError:
        return any(line.strip().startswith("thickness: ") for line in message.splitlines()[1:])
    if ": the walls " in message:
        return True
    named = re.search(r": walls? (\d+)(?: and (\d+))? ", message)
    return named is not None and all(int(i) < len(walls) for i in named.groups() if i is not None)


@settings(max_examples=60, deadline=None)
@given(
    key=st.sampled_from(
        [
            "world.n_robots",
            "world.n_packages",
            "world.floor",
            "world.sensing.size",
            "world.sensing.cell",
            "world.laser.length",
            "world.physics_dt",
            "ism.grid",
            "mode",
            "layout",
            "seed",
            "ppo.batch_size",
            "world.nonsense",
        ]
    ),
    value=junk,
)
def test_any_override_loads_or_is_refused_naming_the_field(key, value):
    try:
        load_experiment(overrides={key: value})
    except UserError as exc:
        assert any(explains(line, key) for line in explaining_lines(str(exc))), str(exc)


def explaining_lines(message: str) -> list[str]:
    """The lines that say what is wrong. A config error opens with a header naming the
    file and every override ("invalid configuration in default.yaml with overrides
    KEY:"), so the key is always in it: the lines under it are the ones to read. A
    one-line message (an unknown layout) is its own explanation."""
    lines = message.splitlines()
    return lines[1:] or lines


def explains(line: str, key: str) -> bool:
    """The line is about `key`: its own check (`  world.floor: Input should be ...`),
    the check of a section holding it that names it in what it says (`  world: Value
    error, spawn_half (45.0) must be inside the floor ... (got {'floor': 1})`), or, for
    the layout, the layout's own refusal (`unknown layout 'x'; available: ...`)."""
    field, _, why = line.strip().partition(": ")
    if field == key:
        return True
    if key.startswith(field + ".") and key[len(field) + 1 :] in why:
        return True
    return key == "layout" and line.startswith(("unknown layout ", "layout file not found: "))


@settings(max_examples=40, deadline=None)
@given(n=st.integers(0, 30), m=st.integers(0, 30), seed=st.integers(0, 1000), spread=st.floats(1, 80))
def test_ism_totals_for_any_points(n, m, seed, spread):
    rng = np.random.default_rng(seed)
    robots = rng.uniform(-50, 50, (max(n, 1), 2))
    packages = np.clip(rng.normal(0, spread, (m, 2)), -50, 50)
    trash = rng.uniform(-50, 50, (n, 2))
    g = ism_global(robots, packages, trash)
    assert g.sum(axis=(1, 2)).tolist() == [len(robots), m, n]
    s = ism_shared(robots, rng.uniform(-np.pi, np.pi, len(robots)), packages, trash)
    assert s[0].sum() == len(robots) and s[1].sum() <= m and s[2].sum() <= n
    assert (s <= g).all()


@settings(max_examples=30, deadline=None)
@given(actions=st.lists(st.integers(-3, 5), min_size=1, max_size=40))
def test_any_action_array_steps_or_is_refused(actions):
    from ism_lab.config import ISMConfig, WorldConfig
    from ism_lab.env import BatchEnv

    env = BatchEnv(WorldConfig(n_packages=3, n_trash=2), ISMConfig(), n_envs=1, n_robots=2, seed=0)
    a = np.array(actions)
    if a.size == 8:
        a = a.reshape(1, 2, 4)
    try:
        env.step(a)
    except UserError as exc:
        assert "action" in str(exc)
