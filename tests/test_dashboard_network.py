"""The Network tab's commands on a real dashboard (real live world, real ISM-Shared
trainer, tiny PPO config): drop, delay, broadcast drop, max age, offline robots and
occlusion act on the live world, the trainer's worlds and events.jsonl; bad values are
refused with a message and change nothing; the ISM panel shows the hub's matrix with
its ages; offline robots are drawn differently; a team that shrinks below an offline
robot drops its mark."""

import json
from pathlib import Path

import numpy as np
import pytest

from ism_lab.dashboard.ism_panel import HUB_LABEL, SHARED_LABEL, in_panel_order
from ism_lab.dashboard.scene import OFFLINE, OFFLINE_SENSING, ROBOT, SENSING
from ism_lab.dashboard.server import Dashboard
from tests.dashboard_helpers import refused, running_dashboard, settle, wait_for


PERFECT = {"drop": 0.0, "delay": 0, "offline": [], "broadcast_drop": 0.0, "max_age": None}


@pytest.fixture(scope="module")
def dash(tmp_path_factory):
    yield from running_dashboard(tmp_path_factory.mktemp("network"))


def events(d: Dashboard, kind: str) -> list[dict]:
    path = Path(d.trainers.info["shared"].run_path) / "events.jsonl"
    rows = [json.loads(line) for line in path.read_text().splitlines()] if path.is_file() else []
    return [e for e in rows if e["kind"] == kind]


def trainer(d: Dashboard) -> dict:
    return d.trainers.info["shared"].status


def robot_colours(d: Dashboard):
    """The robots' and sensing squares' colours in a scene frame drawn after now."""
    frames = d.scene.frames
    wait_for(lambda: d.scene.frames > frames + 1, what="a scene frame")
    return np.asarray(d.scene.robots.handle.batched_colors), np.asarray(d.scene.sensing.handle.batched_colors)


def still(d: Dashboard) -> None:
    """Nearly stop the live world (0.1 decisions/s), so a click lands where a robot was read."""
    d.submit("speed", value=0.01)
    settle(d)


def test_bad_network_values_are_refused_and_change_nothing(dash):
    settle(dash)
    before, hub, status = dash.describe(), dash.live.env.hub, dict(trainer(dash))
    for bad in (1.5, -0.1, "often", float("nan"), True):
        assert "upload drop must be a probability from 0 to 1" in refused(dash, "comm", drop=bad)
    assert "broadcast drop must be a probability from 0 to 1" in refused(dash, "comm", broadcast_drop=2)
    for bad in (-1, 2.5, 1001, "soon"):
        assert "delay must be a whole number of decisions" in refused(dash, "comm", delay=bad)
    for bad in (-3, "soon", 1.5):
        assert "max age must be a whole number of decisions >= 0" in refused(dash, "comm", max_age=bad)
    assert "robot 7 does not exist: the team has 4 robots (0..3)" in refused(dash, "comm", offline="1, 7")
    assert "robot 4 does not exist" in refused(dash, "comm", offline=[4])
    for bad in ("-1", "one", "1.5"):
        assert "offline robots are robot numbers" in refused(dash, "comm", offline=bad)
    assert "unknown network setting 'jitter'" in refused(dash, "comm", drop=0.5, jitter=1)
    assert "walls block the view: expected on or off" in refused(dash, "occlusion", value="yes")
    # A good value next to a bad one in the same command is not applied either.
    assert "delay must be" in refused(dash, "comm", drop=0.5, delay=-1)
    # The same through the queue, as the browser sends them: a notification each.
    dash.submit("comm", drop=1.5)
    dash.submit("comm", offline="9")
    settle(dash)
    assert any("robot 9 does not exist" in text and error for text, error in dash.notices)
    after = dash.describe()
    for key in ("state", "live_comm", "live_occlusion", "live_hub", "live_robots"):
        assert after[key] == before[key], key
    assert dash.live.env.hub is hub is None and after["errors"] == []
    assert trainer(dash)["comm"] == status["comm"] == PERFECT
    assert events(dash, "comm") == [] and events(dash, "occlusion") == []


def test_network_changes_reach_the_live_world_the_trainer_and_events(dash):
    dash.submit("comm", drop=0.3)
    dash.submit("comm", delay=2)
    dash.submit("comm", max_age="25")
    settle(dash)
    want = {**PERFECT, "drop": 0.3, "delay": 2, "max_age": 25}
    assert dash.state.comm == want and dash.describe()["live_comm"] == want and dash.live.env.hub is not None
    # The trainer's worlds run with it (its status reports its env, not just its config).
    wait_for(lambda: trainer(dash).get("comm") == want and trainer(dash).get("hub"), what="the trainer's network")
    rows = wait_for(lambda: len(events(dash, "comm")) >= 3 and events(dash, "comm"), what="comm events")
    assert [e["changed"] for e in rows[-3:]] == [["drop"], ["delay"], ["max_age"]]
    assert rows[-1]["drop"] == 0.3 and rows[-1]["delay"] == 2 and rows[-1]["max_age"] == 25
    assert all(isinstance(e["step"], int) and e["step"] >= 0 for e in rows)
    config = json.loads(
        json.dumps(
            __import__("yaml").safe_load((Path(dash.trainers.info["shared"].run_path) / "config.yaml").read_text())
        )
    )
    assert config["comm"] == want  # eval and resume rebuild the run with its network

    dash.submit("occlusion", value=True)
    settle(dash)
    assert dash.state.occlusion and dash.live.occlusion
    wait_for(lambda: trainer(dash).get("occlusion") is True, what="the trainer's occlusion")
    assert wait_for(lambda: events(dash, "occlusion"), what="the occlusion event")[-1]["value"] is True

    # The ISM panel shows the hub's matrix, hatched by age, under its own label.
    panel = dash.ism_panel
    updates = panel.updates
    wait_for(lambda: panel.updates > updates + 3, what="ISM panel refreshes")
    hub = panel.last_hub
    np.testing.assert_array_equal(dash.isms["shared"], in_panel_order(hub["matrix"], hub["layers"]))
    assert panel.shared_img.label == HUB_LABEL and panel.legend_img.visible
    assert "**Hub**: holds uploads of" in dash.ism_panel.summary.content
    assert np.isfinite(hub["ages"]).any() and np.nanmin(hub["ages"]) >= 2  # 2 decisions late at best

    # "Perfect network" puts the paper's ISM-Shared back everywhere.
    dash.submit("perfect_network")
    dash.submit("occlusion", value=False)
    settle(dash)
    assert dash.state.comm == PERFECT and dash.live.env.hub is None and not dash.live.occlusion
    wait_for(
        lambda: panel.last_hub is None and panel.shared_img.label == SHARED_LABEL and not panel.legend_img.visible,
        what="the panel back to Algorithm 1",
    )
    wait_for(
        lambda: (
            trainer(dash).get("comm") == PERFECT
            and not trainer(dash).get("hub")
            and trainer(dash).get("occlusion") is False
        ),
        what="the trainer back on a perfect network",
    )


def test_offline_robots_are_drawn_dark_and_the_click_tool_toggles_them(dash):
    still(dash)
    dash.submit("comm", offline="1, 3,")  # as typed: the trailing comma is fine
    settle(dash)
    assert dash.state.comm["offline"] == [1, 3] and dash.live.env.hub is not None
    body, frame = robot_colours(dash)
    assert body[[1, 3]].tolist() == [list(OFFLINE)] * 2 and tuple(frame[1]) == OFFLINE_SENSING
    assert tuple(frame[0]) == SENSING and tuple(body[0]) in (ROBOT, (165, 165, 175))  # blue, or grey if frozen

    # The World tab's tool: click a robot to take it offline, again to bring it back.
    dash.submit("tool", value="offline")
    x, y = dash.live.snapshot()["robots"][2]
    dash.submit("click", origin=(x + 0.3, y, 80.0), direction=(0.0, 0.0, -1.0))
    settle(dash)
    assert dash.state.comm["offline"] == [1, 2, 3] and robot_colours(dash)[0][2].tolist() == list(OFFLINE)
    x, y = dash.live.snapshot()["robots"][1]
    dash.submit("click", origin=(x, y - 0.3, 80.0), direction=(0.0, 0.0, -1.0))
    settle(dash)
    assert dash.state.comm["offline"] == [2, 3]
    robots = dash.live.snapshot()["robots"]
    far = next(p for p in ((-40, -40), (40, 40), (-40, 40), (40, -40)) if np.linalg.norm(robots - p, axis=1).min() > 10)
    assert "no robot at" in refused(dash, "click", origin=(*far, 80.0), direction=(0.0, 0.0, -1.0))
    assert dash.state.comm["offline"] == [2, 3]
    wait_for(lambda: trainer(dash).get("comm", {}).get("offline") == [2, 3], what="the trainer's offline robots")


def test_a_smaller_team_drops_the_marks_of_the_robots_that_leave(dash):
    dash.submit("tool", value="package")
    dash.submit("comm", offline="1, 3")
    settle(dash)
    assert "team size must be" in refused(dash, "team_size", value=40)
    assert dash.state.comm["offline"] == [1, 3] and dash.live.n_robots == 4
    dash.submit("team_size", value=3)
    settle(dash)
    assert dash.state.team_size == 3 and dash.live.n_robots == 3
    assert dash.state.comm["offline"] == [1] and dash.live.env.comm.offline == [1]
    assert "robot 3 left the team, so it is no longer marked offline (still offline: 1)" in dash.notices[-1][0]
    wait_for(
        lambda: trainer(dash).get("team_size") == 3 and trainer(dash)["comm"]["offline"] == [1],
        what="the trainer's new team with its network",
    )
    last = wait_for(lambda: events(dash, "team_size"), what="the team_size event")[-1]
    assert last["value"] == 3 and last["offline"] == [1] and last["offline_left"] == [3]

    # The remove tool takes a robot out of the live world alone: marks move with the
    # robots, and the trainers follow the live world's network.
    dash.submit("tool_target", value="live")
    dash.submit("tool", value="remove")
    x, y = dash.live.snapshot()["robots"][0]
    dash.submit("click", origin=(x, y, 80.0), direction=(0.0, 0.0, -1.0))
    settle(dash)
    assert dash.live.n_robots == 2 and dash.state.comm["offline"] == [0] == dash.live.env.comm.offline
    moved = wait_for(lambda: [e for e in events(dash, "comm") if "reason" in e], what="the comm event")
    assert moved[-1]["reason"] == "robot 0 removed" and moved[-1]["offline"] == [0]
    # And from the live and the training worlds: the trainer's team loses robot 0 too, and
    # its marks move the same way (one `remove` event, no separate network change)
    dash.submit("tool_target", value="both")
    dash.submit("team_size", value=3)
    dash.submit("comm", offline="1")
    settle(dash)
    x, y = dash.live.snapshot()["robots"][0]
    dash.submit("click", origin=(x, y, 80.0), direction=(0.0, 0.0, -1.0))
    settle(dash)
    assert dash.live.n_robots == 2 and dash.state.team_size == 2 and dash.state.comm["offline"] == [0]
    wait_for(
        lambda: trainer(dash).get("team_size") == 2 and trainer(dash)["comm"]["offline"] == [0],
        what="the trainer's team without robot 0",
    )
    removed = wait_for(lambda: [e for e in events(dash, "remove") if e.get("target") == "both"], what="the event")
    assert removed[-1]["object"] == "robot" and removed[-1]["robot"] == 0
    dash.submit("speed", value=1.0)

    # The export carries the network of the run.
    dash.last_export = None
    dash.submit("export")
    folder = wait_for(lambda: dash.last_export, what="the export")
    summary = json.loads((folder / "summary.json").read_text())
    assert summary["settings"]["comm"] == dash.state.comm and summary["settings"]["occlusion"] is False
    assert "## Network and sensing" in (folder / "summary.md").read_text()
    assert dash.describe()["errors"] == []
