"""The World tab's tools on the training worlds, through the dashboard's queue and a real
trainer process: a click sent to the training worlds lands in the trainer (and only
there), a click they cannot take changes nothing anywhere, a schedule file plays live,
and `ism-lab schedule --from-run` writes what the session did."""

import json
from pathlib import Path

import numpy as np
import pytest

from ism_lab.cli import main
from ism_lab.errors import UserError
from ism_lab.interventions.schedule import load_schedule
from tests.dashboard_helpers import refused, running_dashboard, settle, trainers_reported, wait_for


@pytest.fixture(scope="module")
def dash(tmp_path_factory):
    yield from running_dashboard(tmp_path_factory.mktemp("dash"))


def events(dash) -> list[dict]:
    path = Path(dash.trainers.info["shared"].run_path) / "events.jsonl"
    return [json.loads(line) for line in path.read_text().splitlines()] if path.is_file() else []


def click(dash, x, y):
    dash.submit("click", origin=(x, y, 80.0), direction=(0.0, 0.0, -1.0))
    settle(dash)


def test_a_click_sent_to_the_training_worlds_lands_there_and_not_in_the_live_world(dash):
    dash.submit("tool_target", value="training")
    dash.submit("tool", value="package")
    click(dash, 12.0, -21.0)
    landed = wait_for(lambda: dash.trainers.info["shared"].changes, what="the trainer to make the change")[-1]
    assert landed["kind"] == "place" and landed["object"] == "package" and (landed["x"], landed["y"]) == (12.0, -21.0)
    assert landed["target"] == "training" and landed["worlds"] + landed["skipped"] == 4 and landed["worlds"] > 0
    # the live world on screen did not get it
    assert not (np.linalg.norm(dash.live.snapshot()["packages"] - [12.0, -21.0], axis=1) < 1e-6).any()
    # one event in the run, at the step the trainer had when it took it (between two updates)
    recorded = [e for e in events(dash) if e["kind"] == "place" and e.get("target") == "training"]
    assert len(recorded) == 1 and recorded[0]["step"] <= dash.trainers.info["shared"].status["steps"]
    shown = dash.panels.world_info.content  # the World tab says where it landed
    assert "ISM-Shared training worlds, step" in shown and "place package (12, -21) in" in shown, shown


def test_a_click_the_training_worlds_cannot_take_changes_neither_world(dash):
    dash.submit("tool_target", value="both")
    dash.submit("tool", value="package")
    settle(dash)
    before_live = dash.live.snapshot()["packages"].copy()
    before_events = len(events(dash))
    # next to the open floor's outer wall: on the floor, but inside the wall's clearance
    message = refused(dash, "click", origin=(49.9, 0.0, 80.0), direction=(0.0, 0.0, -1.0))
    assert "the training worlds cannot take this" in message and "(49.9, 0.0)" in message
    np.testing.assert_array_equal(dash.live.snapshot()["packages"], before_live)
    assert len(events(dash)) == before_events
    # a robot number the team does not have: the remove tool names robots by the live world's
    dash.submit("tool", value="robot")
    settle(dash)
    n = dash.state.team_size
    message = refused(dash, "click", origin=(49.9, 0.0, 80.0), direction=(0.0, 0.0, -1.0))
    assert "cannot place a robot" in message and dash.state.team_size == n and dash.live.n_robots == n


def test_a_schedule_plays_live_and_from_run_writes_what_the_session_did(dash, tmp_path):
    path = tmp_path / "live.yaml"
    path.write_text("- step: 0\n  change: {kind: respawn_items}\n- step: 600\n  change: {kind: comm, drop: 0.2}\n")
    bad = tmp_path / "bad.yaml"
    bad.write_text("- step: 0\n  change: {kind: offline, robot: 9}\n")
    assert "bad.yaml:1: entry 0: offline at step 0: no robot 9" in refused(dash, "play_schedule", path=str(bad))
    dash.submit("tool_target", value="live")
    dash.submit("respawn")  # the live world alone: an event, but no change of the training
    dash.submit("tool_target", value="both")
    settle(dash)
    wait_for(lambda: [e for e in events(dash) if e.get("target") == "live"], what="the live world's event")
    start = dash.trainers.info["shared"].status["steps"]
    seen = len(dash.trainers.info["shared"].changes)
    dash.submit("play_schedule", path=str(path))
    wait_for(lambda: len(dash.trainers.info["shared"].changes) >= seen + 2, timeout=120, what="both changes to land")
    respawn, comm = dash.trainers.info["shared"].changes[seen : seen + 2]
    assert respawn["kind"] == "respawn_items" and respawn["worlds"] == 4 and respawn["step"] >= start
    assert comm["kind"] == "comm" and comm["drop"] == 0.2 and comm["step"] >= respawn["scheduled"] + 600
    wait_for(lambda: dash.trainers.info["shared"].status["comm"]["drop"] == 0.2, what="the trainer's network")
    # the Plots tab's reward chart marks the changes on the curve of the mode on screen
    wait_for(lambda: np.isfinite(dash.plots.reward.data[-1]).sum() >= 1, timeout=120, what="a change marked")

    # what the session did to the training worlds, as a schedule (the live-only edits left out)
    out = tmp_path / "back.yaml"
    assert main(["schedule", "--from-run", dash.trainers.info["shared"].run_path, "--out", str(out)]) == 0
    kinds = [e.change.kind for e in load_schedule(out).entries]
    made = [e["kind"] for e in events(dash) if e["kind"] in ("place", "remove", "respawn_items", "comm")]
    made_live = [e["kind"] for e in events(dash) if e.get("target") == "live"]
    assert kinds[-2:] == ["respawn_items", "comm"] and len(kinds) == len(made) - len(made_live), (kinds, made)


def test_a_schedule_played_live_moves_the_dashboards_state_and_controls_with_the_trainer(dash, tmp_path):
    """A scheduled change of team, layout, network or occlusion lands in the trainer; the
    dashboard's state for that mode, the experiment it would start the mode's next
    trainer with, the live world and the Train and Network tabs' controls follow it,
    and nothing goes back to the trainer (no second event, no new run)."""
    shared = dash.trainers.info["shared"]
    assert (dash.state.team_size, dash.state.layout, dash.state.occlusion) == (4, "open", False)
    path = tmp_path / "grow.yaml"
    path.write_text(
        "- step: 0\n  change: {kind: team_size, value: 6}\n"
        "- step: 0\n  change: {kind: layout, value: office}\n"
        "- step: 0\n  change: {kind: comm, drop: 0.35}\n"
        "- step: 0\n  change: {kind: occlusion, value: true}\n"
    )
    run, seen = shared.run_path, len(shared.changes)
    dash.submit("play_schedule", path=str(path))
    wait_for(lambda: len(shared.changes) >= seen + 4, timeout=120, what="the schedule's four changes to land")
    settle(dash)
    # the state, for the mode on screen
    s = dash.describe()["state"]
    assert (s["team_size"], s["layout"], s["comm"]["drop"], s["occlusion"]) == (6, "office", 0.35, True)
    exp = dash.experiments.for_mode("shared")  # what the mode's next trainer would start with
    assert (exp.world.n_robots, exp.layout, exp.comm.drop, exp.world.sensing.occlusion) == (6, "office", 0.35, True)
    # the controls: the Train tab's team size and layout, the Network tab's drop and occlusion
    p = dash.panels
    assert p.team.value == 6 and p.layouts[p.layout.value] == "office", (p.team.value, p.layout.value)
    assert p.drop.value == 0.35 and p.occlusion.value is True
    # the live world on screen runs the same
    assert dash.live.n_robots == 6 and dash.live.layout_name == "office" and dash.live.occlusion
    assert dash.live.env.comm.drop == 0.35
    # no echo: the trainer made each change once, in the same run, and heard nothing back
    wait_for(lambda: shared.status.get("team_size") == 6, what="the trainer's status")
    trainers_reported(dash)
    assert shared.run_path == run and len(shared.changes) == seen + 4
    mine = [e for e in events(dash) if e["kind"] in ("team_size", "layout", "occlusion")]
    assert [e.get("source") for e in mine[-3:]] == ["schedule"] * 3 and len(mine) == 3, mine
    # another mode keeps its own: its trainer never played the schedule
    other = dash.experiments.for_mode("local")
    assert (other.world.n_robots, other.layout, other.world.sensing.occlusion) == (4, "open", False)
    # and the controls show each mode's own when it comes on screen, the live world too
    dash.submit("mode", value="local")
    settle(dash)
    assert (p.team.value, p.layouts[p.layout.value], p.occlusion.value) == (4, "open", False)
    assert dash.live.n_robots == 4 and dash.live.layout_name == "open" and not dash.live.occlusion
    dash.submit("mode", value="shared")
    settle(dash)
    assert (p.team.value, p.layouts[p.layout.value], p.drop.value) == (6, "office", 0.35)
    assert dash.live.n_robots == 6 and dash.live.layout_name == "office" and dash.live.env.comm.drop == 0.35


def test_a_change_reported_after_the_dashboard_changed_the_same_again_leaves_the_dashboards(dash):
    """A robot placed in the training worlds, and at once a new team size: the trainer
    reports the placement's team (one more) before it takes the new size, and the
    dashboard keeps the size it sent last, as the trainer ends up with."""
    from ism_lab.interventions.changes import Setting, parse_change

    shared = dash.trainers.info["shared"]
    setting = Setting.of(dash.experiments.for_mode("shared"))

    def fits(x, y) -> bool:
        try:
            parse_change({"kind": "place", "object": "robot", "x": x, "y": y}).check(setting)
            return True
        except UserError:
            return False

    spot = next((x, y) for x in range(-40, 41, 5) for y in range(-40, 41, 5) if fits(float(x), float(y)))
    n, seen = dash.state.team_size, len(shared.changes)
    dash.submit("tool_target", value="training")
    dash.submit("tool", value="robot")
    dash.submit("click", origin=(*spot, 80.0), direction=(0.0, 0.0, -1.0))
    dash.submit("team_size", value=n - 1)
    wait_for(lambda: len(shared.changes) > seen, what="the placement to land")
    assert shared.changes[seen]["kind"] == "place"
    wait_for(lambda: shared.status.get("team_size") == n - 1, what="the trainer's new team")
    settle(dash)
    assert dash.state.team_size == n - 1 and dash.panels.team.value == n - 1 and dash.live.n_robots == n - 1
    dash.submit("tool_target", value="both")
    settle(dash)


def test_a_smaller_team_takes_its_leaving_robots_offline_mark_in_the_dashboards_state_too(dash, tmp_path):
    """A schedule marks ISM-Shared's last robot offline; a smaller team, sent to every
    mode while Local is on screen, makes that robot leave, and its trainer drops the mark with it (a network may
    not name a robot the team lacks). The dashboard's state for ISM-Shared follows the
    trainer's whole setting, so it does not keep the mark either: the next network sent
    from the controls would otherwise name a robot the team lacks and be refused."""
    shared = dash.trainers.info["shared"]
    dash.submit("mode", value="shared")
    settle(dash)
    n, seen = dash.state.team_size, len(shared.changes)
    path = tmp_path / "offline.yaml"
    path.write_text(f"- step: 0\n  change: {{kind: offline, robot: {n - 1}}}\n")
    dash.submit("play_schedule", path=str(path))
    wait_for(lambda: len(shared.changes) > seen, timeout=120, what="robot offline to land")
    settle(dash)
    assert dash.state.comm["offline"] == [n - 1]
    dash.submit("mode", value="local")  # the smaller team sent with another mode on screen
    dash.submit("team_size", value=n - 1)
    wait_for(lambda: shared.status.get("team_size") == n - 1, timeout=120, what="ISM-Shared's new team")
    trainers_reported(dash)
    dash.submit("mode", value="shared")
    settle(dash)
    assert shared.status["comm"]["offline"] == []  # the trainer dropped the leaving robot's mark
    assert dash.state.team_size == n - 1 and dash.state.comm["offline"] == []
    assert dash.experiments.for_mode("shared").comm.offline == []
    # so a network sent from the controls now is taken, not refused for robot n - 1
    dash.submit("comm", drop=0.1)
    wait_for(lambda: shared.status["comm"]["drop"] == 0.1, timeout=120, what="the new network")
    dash.submit("comm", drop=0.0)
    dash.submit("team_size", value=n)
    wait_for(lambda: shared.status.get("team_size") == n, timeout=120, what="the team back")
