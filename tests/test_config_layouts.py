"""Configs and layouts: valid ones load, bad ones are refused with a message naming the
field (or wall) and the file."""

import subprocess
import sys
import json

import numpy as np
import pytest

from ism_lab.config import load_experiment
from ism_lab.errors import ConfigError
from ism_lab.layouts import _label_components, available_layouts, load_layout


def test_shipped_layouts_load_and_match_the_paper():
    assert {"open", "simple_walls", "office"} <= set(available_layouts())
    assert len(load_layout("open").interior) == 0
    assert len(load_layout("simple_walls").interior) == 2
    assert len(load_layout("office").interior) == 7


def test_default_experiment_is_the_paper_setup():
    cfg = load_experiment()
    w = cfg.world
    assert (w.floor, w.n_robots, w.n_packages, w.n_trash) == (100, 4, 25, 10)
    assert (w.episode_length, w.laser.length, w.laser.freeze_decisions, w.sensing.size) == (1000, 25, 40, 20)
    assert (cfg.ism.grid, cfg.mode, cfg.layout) == (10, "shared", "open")


@pytest.mark.parametrize(
    "overrides,needle",
    [
        ({"world.n_robots": 0}, "world.n_robots"),
        ({"world.n_packages": -3}, "world.n_packages"),
        ({"world.sensing.size": 200}, "larger than the floor"),
        ({"world.colour": "blue"}, "world.colour: unknown key"),
        ({"world.n_trash": "many"}, "world.n_trash"),
        ({"mode": "telepathy"}, "mode"),
        ({"ism.grid": 0}, "ism.grid"),
    ],
)
def test_bad_values_are_refused_naming_the_field_and_file(overrides, needle):
    with pytest.raises(ConfigError) as err:
        load_experiment(overrides=overrides)
    assert needle in str(err.value) and "default.yaml" in str(err.value)


def test_bad_yaml_file(tmp_path):
    f = tmp_path / "exp.yaml"
    f.write_text("world: {n_robots: 4\n")
    with pytest.raises(ConfigError, match="not valid YAML"):
        load_experiment(f)
    f.write_text("- just\n- a list\n")
    with pytest.raises(ConfigError, match="mapping"):
        load_experiment(f)
    with pytest.raises(ConfigError, match="not found"):
        load_experiment(tmp_path / "missing.yaml")


def write_layout(tmp_path, walls, name="mine"):
    f = tmp_path / f"{name}.yaml"
    f.write_text(f"name: {name}\nwalls: {json.dumps(walls)}\n")
    return f


def test_a_user_layout_file_is_accepted_by_path(tmp_path):
    f = write_layout(tmp_path, [[[-50, 0], [30, 0]]])
    layout = load_layout(f)
    assert layout.name == "mine" and len(layout.interior) == 1
    cfg = load_experiment(overrides={"layout": str(f)})
    assert cfg.layout == str(f)


@pytest.mark.parametrize(
    "walls,needle",
    [
        ([[[-60, 0], [0, 0]]], "outside the floor"),
        ([[[5, 5], [5, 5]]], "zero length"),
        ([[[-20, 0], [10, 0]], [[0, 0], [20, 0]]], "overlap"),
        ([[[-50, 0], [50, 0]]], "cut off"),  # splits the floor in two
        ([[[10, 10], [10, 30]], [[10, 30], [30, 30]], [[30, 30], [30, 10]], [[30, 10], [10, 10]]], "cut off"),
        ([[[-50, 0], [48.5, 0]]], "cut off"),  # gap too narrow for a robot
    ],
)
def test_broken_layouts_are_refused(tmp_path, walls, needle):
    f = write_layout(tmp_path, walls)
    with pytest.raises(ConfigError, match=needle):
        load_layout(f)


def _flood_fill_labels(mask: np.ndarray) -> np.ndarray:
    """The plain definition: each free cell labelled with the flat index of the first
    cell of its 4-connected region, found by a breadth-first walk from that cell."""
    labels = np.zeros(mask.shape, dtype=np.int64)
    seen = np.zeros(mask.shape, dtype=bool)
    for start in zip(*np.nonzero(mask)):
        if seen[start]:
            continue
        seen[start] = True
        queue = [start]
        for r, c in queue:
            labels[r, c] = start[0] * mask.shape[1] + start[1]
            for nr, nc in ((r - 1, c), (r + 1, c), (r, c - 1), (r, c + 1)):
                if 0 <= nr < mask.shape[0] and 0 <= nc < mask.shape[1] and mask[nr, nc] and not seen[nr, nc]:
                    seen[nr, nc] = True
                    queue.append((nr, nc))
    return labels


def test_the_reachability_check_labels_regions_as_a_flood_fill_does():
    """What the "cut off" check counts: combs, spirals and islands of random rasters."""
    rng = np.random.default_rng(0)
    for _ in range(200):
        rows, cols = rng.integers(1, 40, size=2)
        mask = rng.random((rows, cols)) < rng.uniform(0.2, 0.9)
        np.testing.assert_array_equal(_label_components(mask), _flood_fill_labels(mask))


def test_unknown_layout_names_the_available_ones():
    with pytest.raises(ConfigError, match="office"):
        load_layout("moonbase")


def run_cli(*args):
    return subprocess.run([sys.executable, "-m", "ism_lab", *args], capture_output=True, text=True, timeout=120)


def test_cli_bad_input_is_one_clear_line_without_traceback():
    r = run_cli("bench", "env", "--layout", "moonbase", "--seconds", "0.2")
    assert r.returncode == 2 and "unknown layout 'moonbase'" in r.stderr and "Traceback" not in r.stderr
    r = run_cli("bench", "env", "--envs", "0")
    assert r.returncode == 2 and "--envs" in r.stderr


def test_bench_env_prints_json_rows():
    r = run_cli(
        "bench", "env", "--json", "--seconds", "0.3", "--envs", "8", "--procs", "1", "--modes", "local", "shared"
    )
    assert r.returncode == 0, r.stderr
    rows = [json.loads(line) for line in r.stdout.splitlines()]
    assert [row["mode"] for row in rows] == ["local", "shared"]
    for row in rows:
        assert row["n_envs"] == 8 and row["n_robots"] == 4 and row["agent_steps_per_s"] > 0
        assert 0 < row["config_and_layout_load_s"] < 60
