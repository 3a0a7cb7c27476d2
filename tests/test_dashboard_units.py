"""The dashboard's pure pieces: geometry of clicks and walls, heatmap orientation,
curve resampling, the status line, the export files, config and host checks."""

import csv
import io
import json
import zipfile

import numpy as np
import pytest

from ism_lab.dashboard import meshes
from ism_lab.dashboard.export import FILES, export_summary
from ism_lab.dashboard.history import History
from ism_lab.dashboard.ism_panel import CELL_PX, GAP_PX, heatmap_strip
from ism_lab.dashboard.plots import resample
from ism_lab.dashboard.actions import floor_point
from ism_lab.dashboard.settings import load_dashboard_config
from ism_lab.dashboard.status import status_markdown
from ism_lab.errors import ConfigError, UserError


def test_floor_point_is_where_the_ray_meets_the_floor():
    # straight down from above (12, -7)
    assert np.allclose(floor_point((12.0, -7.0, 80.0), (0.0, 0.0, -1.0)), (12.0, -7.0))
    # slanted: from (0, 0, 10) along (1, 1, -1)/sqrt(3) hits z=0 at (10, 10)
    d = np.array([1.0, 1.0, -1.0]) / np.sqrt(3)
    assert np.allclose(floor_point((0.0, 0.0, 10.0), d), (10.0, 10.0))
    with pytest.raises(UserError, match="does not point at the floor"):
        floor_point((0.0, 0.0, 10.0), (0.0, 1.0, 0.2))


def test_yaw_quaternions_turn_about_z():
    q = meshes.yaw_quaternions(np.array([0.0, np.pi / 2]))
    assert np.allclose(q[0], [1, 0, 0, 0])
    assert np.allclose(q[1], [np.cos(np.pi / 4), 0, 0, np.sin(np.pi / 4)])


def test_meshes_are_closed_and_indexed_in_range():
    for v, f in (
        meshes.unit_box(),
        meshes.cylinder(),
        meshes.octahedron_sphere(),
        meshes.square_frame(0.1),
        meshes.flat_tile(),
    ):
        assert f.min() >= 0 and f.max() < len(v) and f.shape[1] == 3
    v, _ = meshes.unit_box()
    assert np.allclose(v.min(0), -0.5) and np.allclose(v.max(0), 0.5)


def test_heatmap_is_drawn_like_the_top_down_camera():
    """Row = x cell, column = y cell in the matrix; on screen x goes right and y up."""
    layers = np.zeros((3, 10, 10))
    layers[1, 9, 9] = 2  # packages, far +x +y corner
    img = heatmap_strip(layers, np.array([1, 2, 1]))
    side = 10 * CELL_PX
    assert img.shape == (side, 3 * side + 2 * GAP_PX, 3)
    packages = img[:, side + GAP_PX : 2 * side + GAP_PX]
    top_right = packages[CELL_PX // 2, side - CELL_PX // 2]
    bottom_left = packages[side - CELL_PX // 2, CELL_PX // 2]
    assert tuple(top_right) == (235, 170, 30)  # full package colour at the top right
    assert tuple(bottom_left) == (255, 255, 255)


def test_resample_leaves_gaps_outside_a_curve():
    grid = np.linspace(0, 100, 11)
    y = resample(np.array([0.0, 50.0]), np.array([1.0, 2.0]), grid)
    assert np.allclose(y[:6], np.linspace(1, 2, 6)) and np.isnan(y[6:]).all()
    assert np.isnan(resample(np.zeros(0), np.zeros(0), grid)).all()


def test_chart_ranges_are_explicit_round_and_ignore_gaps():
    from ism_lab.dashboard.plots import _range

    y = _range([np.array([-10.5, np.nan, -1.0]), np.array([np.nan])])
    assert y["auto"] is False and y["range"] == (-12.5, 0.0)
    assert _range([np.array([0.0, 327_680.0])], pad=False)["range"] == (0.0, 500_000.0)
    lo, hi = _range([np.array([3.0])])["range"]
    assert lo < 3.0 < hi
    assert _range([np.array([np.nan])])["range"] == (0.0, 1.0)


def test_status_line_reports_progress_and_eta():
    text, progress = status_markdown(
        mode="shared",
        status={"steps": 250_000, "steps_per_s": 1000.0, "wall_time": 250.0, "episodes_total": 12},
        error=None,
        paused=False,
        train_all=False,
        target=2_500_000,
        scene_rate=30.0,
        live=(4, 25, 10),
        others={"local": 10_000, "global": None},
    )
    assert progress == pytest.approx(10.0)
    assert "250,000" in text and "1,000 steps/s" in text and "ETA 0:37:30" in text and "episodes 12" in text
    assert "Local-MARL 10,000" in text
    paused, _ = status_markdown(
        mode="local",
        status={"steps": 5},
        error=None,
        paused=True,
        train_all=False,
        target=10,
        scene_rate=0,
        live=(1, 0, 0),
        others={},
    )
    assert "paused" in paused and "ETA -" in paused


def test_dashboard_config_refuses_bad_values(tmp_path):
    cfg = load_dashboard_config()
    assert (cfg.mode, cfg.layout, cfg.team_size) == ("shared", "open", 4)  # the default
    with pytest.raises(ConfigError, match="team_size"):
        load_dashboard_config(overrides={"team_size": 17})
    bad = tmp_path / "d.yaml"
    bad.write_text("colour: blue\n")
    with pytest.raises(ConfigError, match="colour: unknown key"):
        load_dashboard_config(bad)


def test_export_writes_the_four_files_and_a_zip(tmp_path):
    h = History(("local", "global", "shared"))
    for i in range(1, 6):
        h.add_metrics(
            "shared",
            {
                "steps": i * 1000,
                "wall_time": i,
                "avg_reward": i * 1.5,
                "packages": 2.0,
                "trash_cleaned": 0.5,
                "episodes": 4,
                "policy_loss": 0.1,
                "value_loss": 1.0,
                "entropy": 3.0,
                "steps_per_s": 900,
            },
        )
        h.add_metrics("local", {"steps": i * 800, "avg_reward": i * 1.0, "episodes": 4})
    run = tmp_path / "shared_open_x"
    run.mkdir()
    (run / "events.jsonl").write_text(json.dumps({"step": 2000, "kind": "team_size", "value": 6}) + "\n")
    folder, data = export_summary(
        "shared_open_x",
        run,
        h,
        {"mode": "shared", "layout": "open", "team_size": 6},
        {"robots": 6, "packages": 25, "trash": 10},
        "shared",
        {"shared": "shared_open_x", "local": "local_open_y", "global": None},
    )
    assert folder == run / "export" and sorted(p.name for p in folder.iterdir()) == sorted(FILES)
    summary = json.loads((folder / "summary.json").read_text())
    shared = next(r for r in summary["modes"] if r["mode"] == "shared")
    assert shared["max_avg_reward"] == 7.5 and shared["steps"] == 5000 and shared["episodes"] == 20
    assert summary["events"][0]["kind"] == "team_size"
    md = (folder / "summary.md").read_text()
    assert "| ISM-Shared | 5,000 | 20 |" in md and "| 2,000 | team_size | value=6 |" in md
    rows = list(csv.DictReader(io.StringIO((folder / "metrics.csv").read_text())))
    assert len(rows) == 10 and {r["mode"] for r in rows} == {"shared", "local"}
    assert (folder / "curves.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    with zipfile.ZipFile(io.BytesIO(data)) as z:
        assert sorted(z.namelist()) == sorted(f"shared_open_x/{f}" for f in FILES)


def test_live_world_glides_robots_between_decisions():
    from ism_lab.config import load_experiment
    from ism_lab.dashboard.live_world import LiveWorld

    live = LiveWorld(load_experiment(), "open", "shared", 4, seed=1)
    live.step(3)
    before = live._before["robots"]
    now = live.snapshot()["robots"]
    assert np.allclose(live.view(0.0)["robots"], before) and np.allclose(live.view(1.0)["robots"], now)
    assert np.allclose(live.view(0.5)["robots"], (before + now) / 2)
    live.set_team_size(6)  # an edit: nothing to glide from, draw what is there
    assert np.allclose(live.view(0.5)["robots"], live.snapshot()["robots"]) and live.n_robots == 6


def test_each_mode_has_its_own_training_setting_and_a_control_sets_every_modes():
    """A change that landed in one mode's training worlds is that mode's (a schedule plays
    in one trainer); the controls show the mode on screen's; a control's change goes to
    every mode, as it goes to every trainer."""
    from dataclasses import replace

    from ism_lab.config import load_experiment
    from ism_lab.dashboard.experiments import Experiments
    from ism_lab.dashboard.live_world import LiveWorld
    from ism_lab.dashboard.state import LiveState

    state = LiveState.start(mode="shared", layout="open", team_size=4, seed=0)
    experiments = Experiments(load_experiment(None), state)
    before = state.setting
    state.adopt("shared", before.adopted({"n_robots": 6, "layout": "office", "comm": {**before.comm, "drop": 0.3}}))
    assert (state.team_size, state.layout, state.comm["drop"]) == (6, "office", 0.3)
    assert experiments.for_mode("shared").world.n_robots == 6 and experiments.for_mode("shared").comm.drop == 0.3
    assert experiments.for_mode("local").world.n_robots == 4 and experiments.for_mode("local").layout == "open"
    assert state.plain()["team_size"] == 6 and state.plain()["settings"]["local"]["team_size"] == 4
    state.mode = "local"
    assert (state.team_size, state.layout, state.comm["drop"]) == (4, "open", 0.0)
    state.occlusion = True
    assert all(s.occlusion for s in state.settings.values()) and state.settings["shared"].team_size == 6

    # the live world makes the change the setting made, and keeps what the two agree on
    live = LiveWorld(experiments.for_mode("shared"), "open", "shared", 4, 0)
    live.place("robot", (30.0, 30.0))  # a robot of the live world alone
    live.follow(before, replace(before, comm={**before.comm, "offline": [4]}, occlusion=True))
    assert live.n_robots == 5 and live.env.comm.offline == [4] and live.occlusion
    after = replace(before, team_size=3, layout="office", comm={**before.comm, "offline": [4]})
    live.follow(before, after)
    assert live.n_robots == 3 and live.layout_name == "office" and live.env.comm.offline == []
