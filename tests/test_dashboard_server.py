"""The dashboard server without a browser: commands go through the same queue the GUI
callbacks use, a real live world and real trainer processes (tiny PPO config) answer,
and bad input is refused without harming anything."""

import json
import os
from pathlib import Path

import numpy as np
import pytest

from ism_lab.dashboard.commands import UnknownCommand
from ism_lab.dashboard.server import Dashboard
from ism_lab.dashboard.trainer_messages import UnknownTrainerName
from tests.dashboard_helpers import refused, running_dashboard, settle, wait_for


@pytest.fixture(scope="module")
def dash(tmp_path_factory):
    yield from running_dashboard(tmp_path_factory.mktemp("dash"))


def clear_spot(snap) -> tuple[float, float]:
    """A point of the open floor with no robot or item within 4 units (so a robot can
    go there, and it is the nearest object to remove again)."""
    things = np.concatenate([snap["robots"], snap["packages"], snap["trash"]])
    for x in np.linspace(-40, 40, 9):
        for y in np.linspace(-40, 40, 9):
            if np.min(np.linalg.norm(things - [x, y], axis=1)) > 4:
                return float(x), float(y)
    raise AssertionError("no clear spot on the floor")


def test_starts_training_the_default_on_a_local_port(dash):
    assert dash.url.startswith("http://127.0.0.1:") and dash.server.get_host() == "127.0.0.1"
    s = dash.describe()
    assert s["state"]["mode"] == "shared" and s["live_robots"] == 4 and s["layout_walls"] == 4
    assert s["trainers"]["shared"]["running"] and s["scene_frames"] > 0


def _autogroup_nice(path: Path) -> int | None:
    """The nice value in an autogroup line ("/autogroup-42 nice 5"), or None where the
    kernel gives none: no autogroup, or a sandbox whose /proc lists the file empty."""
    try:
        words = path.read_text().split()
    except OSError:
        return None
    if len(words) >= 2 and words[-2] == "nice" and words[-1].lstrip("-").isdigit():
        return int(words[-1])
    return None


def _can_set_autogroup() -> bool:
    """Whether this machine lets a process set its session's nice value (a container may
    mount /proc read-only): this process writes back the value it has."""
    own = Path("/proc/self/autogroup")
    value = _autogroup_nice(own)
    if value is None:
        return False
    try:
        own.write_text(str(value))
        return True
    except OSError:
        return False


def test_the_trainer_gives_way_as_configured(dash):
    """trainer_nice (5 in the tests' dashboards): the running trainer's nice value, and
    its session's where the kernel weighs sessions (autogroup), which is what counts
    against the server and the browser."""
    assert dash.cfg.trainer_nice == 5
    pid = dash.trainers.procs["shared"].process.pid
    # os.nice adds to what the trainer inherited from the server (here, this process)
    expected = min(19, os.getpriority(os.PRIO_PROCESS, 0) + dash.cfg.trainer_nice)
    wait_for(lambda: os.getpriority(os.PRIO_PROCESS, pid) == expected, what="the trainer's nice value")
    group = Path(f"/proc/{pid}/autogroup")
    if _can_set_autogroup():
        assert _autogroup_nice(group) == dash.cfg.trainer_nice


def test_bad_input_is_refused_and_changes_nothing(dash):
    before = dash.describe()
    for bad in (0, 17, 2.5, "many", float("nan")):
        assert "team size must be a whole number from 1 to 16" in refused(dash, "team_size", value=bad)
    assert "outside the floor" in refused(dash, "click", origin=(70.0, 0.0, 80.0), direction=(0.0, 0.0, -1.0))
    # (49.6, 0) is inside the east outer wall (1 unit thick, centred on x = 50)
    assert "wall" in refused(dash, "click", origin=(49.6, 0.0, 80.0), direction=(0.0, 0.0, -1.0))
    assert "does not point at the floor" in refused(dash, "click", origin=(0, 0, 80.0), direction=(0, 0.1, 1.0))
    assert "unknown layout" in refused(dash, "layout", value="castle")
    assert "unknown mode" in refused(dash, "mode", value="telepathy")
    # the tests' tiny experiment has one hidden layer, where a CommNet needs two: the mode
    # (or training every mode) is refused with the reason, before the live world changes
    # (it used to switch, then fail every frame while its trainer died)
    needs = "mode commnet needs ppo.num_layers >= 2 (the message of the first layer is read by the second), got 1"
    assert needs in refused(dash, "mode", value="commnet")
    assert needs in refused(dash, "train_all", value=True)
    assert dash.live.mode == before["state"]["mode"] and "commnet" not in dash.trainers.procs
    # A misspelt name is our bug, not the user's: refused where it is written, queued never.
    with pytest.raises(UnknownCommand, match="no_such_command"):
        dash.submit("no_such_command")
    with pytest.raises(UnknownTrainerName, match="pasue"):
        dash.trainers.send("shared", "pasue")
    with pytest.raises(UnknownTrainerName, match="configur"):
        dash.trainers.broadcast("configur", team_size=3)
    # The same requests through the queue, as the GUI sends them: survived, nothing changed.
    dash.submit("team_size", value=40)
    dash.submit("click", origin=(0.0, 0.0, 80.0), direction=(0.0, 0.0, 1.0))
    settle(dash)
    after = dash.describe()
    assert after["state"] == before["state"] and after["live_robots"] == before["live_robots"]
    assert after["errors"] == [] and dash._thread.is_alive()


def test_a_mode_the_experiment_cannot_run_is_refused_before_anything_starts(tmp_path):
    from ism_lab.errors import ConfigError
    from tests.dashboard_helpers import dashboard_config, free_port

    for settings in ({"mode": "commnet"}, {"start_modes": ["shared", "commnet"]}, {"train_all_modes": True}):
        with pytest.raises(
            ConfigError,
            match="the experiment CommNet would run with here:\n  \\(top level\\): mode "
            "commnet needs ppo.num_layers >= 2",
        ):
            Dashboard(dashboard_config(tmp_path, **settings), host="127.0.0.1", port=free_port())
    assert not (tmp_path / "runs").exists()  # nothing started, nothing written


def test_click_places_and_removes_items_where_clicked(dash):
    dash.submit("tool", value="package")
    dash.submit("click", origin=(10.0, -20.0, 80.0), direction=(0.0, 0.0, -1.0))
    settle(dash)
    pk = dash.describe()["live_packages"]
    assert np.min(np.linalg.norm(pk - [10.0, -20.0], axis=1)) < 1e-6
    dash.submit("tool", value="trash")
    dash.submit("click", origin=(-15.0, 5.0, 80.0), direction=(0.0, 0.0, -1.0))
    settle(dash)
    assert np.min(np.linalg.norm(dash.describe()["live_trash"] - [-15.0, 5.0], axis=1)) < 1e-6
    dash.submit("tool", value="robot")
    n = dash.live.n_robots
    spot = clear_spot(dash.live.snapshot())
    dash.submit("click", origin=(*spot, 80.0), direction=(0.0, 0.0, -1.0))
    settle(dash)
    assert dash.live.n_robots == n + 1, dash.notices[-3:]
    dash.submit("tool", value="remove")
    dash.submit("click", origin=(*spot, 80.0), direction=(0.0, 0.0, -1.0))
    settle(dash)
    assert dash.live.n_robots == n
    dash.submit("respawn")
    settle(dash)
    assert not (np.linalg.norm(dash.describe()["live_packages"] - [10.0, -20.0], axis=1) < 1e-6).any()
    run = Path(dash.trainers.info["shared"].run_path)
    wanted = {("place", "package"), ("remove", "robot"), ("respawn_items", None)}

    def logged():  # the trainer appends them as they reach it: wait for all three
        if not (run / "events.jsonl").is_file():
            return None
        kinds = {(e["kind"], e.get("object")) for e in map(json.loads, (run / "events.jsonl").read_text().splitlines())}
        return kinds if wanted <= kinds else None

    assert wanted <= wait_for(logged, what="the place, remove and respawn events in events.jsonl")


def test_team_size_layout_and_mode_act_live_and_are_recorded(dash):
    dash.submit("team_size", value=6)
    dash.submit("layout", value="simple_walls")
    settle(dash)
    s = dash.describe()
    assert s["state"]["team_size"] == 6 and s["live_robots"] == 6 and s["layout_walls"] == 6
    wait_for(
        lambda: (
            dash.trainers.info["shared"].status.get("team_size") == 6
            and dash.trainers.info["shared"].status.get("layout") == "simple_walls"
        ),
        what="the trainer to follow",
    )

    # Switching mode: same world on screen, other policy; the new mode trains, the old one waits.
    at = dash.live.decisions
    robots = dash.live.snapshot()["robots"]
    dash.submit("mode", value="local")
    settle(dash)
    assert dash.live.mode == "local" and dash.live.n_robots == 6
    # moved on, not re-spawned: no further than a robot drives in the decisions taken
    # meanwhile (3.3 units each at full speed, 4.7 diagonally; a loaded machine's loop
    # catches up several at once)
    moved = np.linalg.norm(dash.live.snapshot()["robots"] - robots, axis=1).max()
    assert moved <= 5.0 * max(1, dash.live.decisions - at), (moved, dash.live.decisions - at)
    wait_for(lambda: dash.trainers.info["local"].status.get("running"), what="the Local trainer to start")
    wait_for(lambda: dash.trainers.info["local"].status.get("team_size") == 6, what="Local to start with 6")
    wait_for(lambda: not dash.trainers.info["shared"].status.get("running"), what="ISM-Shared to wait")
    shared_steps = dash.trainers.info["shared"].status["steps"]
    wait_for(lambda: "local" in dash.live.weights_step, what="Local weights in the live world")
    dash.submit("mode", value="shared")
    settle(dash)
    wait_for(lambda: dash.trainers.info["shared"].status.get("running"), what="ISM-Shared to resume")
    wait_for(lambda: dash.trainers.info["shared"].status["steps"] > shared_steps, what="ISM-Shared to go on")
    # It kept its progress: the run folder and the step count are the same ones.
    run = Path(dash.trainers.info["shared"].run_path)
    events = [json.loads(line) for line in (run / "events.jsonl").read_text().splitlines()]
    kinds = [e["kind"] for e in events]
    assert {"team_size", "layout", "mode"} <= set(kinds)
    mode_events = [e for e in events if e["kind"] == "mode"]
    assert mode_events[-2]["shown"] == "local" and mode_events[-1]["shown"] == "shared"
    assert all(e["step"] <= dash.trainers.info["shared"].status["steps"] for e in events)


def test_metrics_reach_the_history_and_export(dash):
    wait_for(lambda: dash.history.modes["shared"].rows, what="metrics rows")
    dash.submit("export")
    folder = wait_for(lambda: dash.last_export, what="the export")
    assert sorted(p.name for p in folder.iterdir()) == ["curves.png", "metrics.csv", "summary.json", "summary.md"]
    assert folder.parent == Path(dash.trainers.info["shared"].run_path)
    # The views refreshed with real metrics (plots, status, heatmaps) without a single error.
    updates = dash.plots.updates
    wait_for(lambda: dash.plots.updates > updates + 1, what="plot refreshes")
    assert dash.describe()["errors"] == [] and "steps/s" in dash.panels.status.content
