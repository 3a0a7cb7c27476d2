"""The dashboard's theatre without a browser: `--watch` on a real sweep output folder and
a real run folder (tests/theatre_fixtures.py), the commands through the same queue the
GUI uses, and what a user relies on: every policy listed, one plays at once, nothing
trains until asked, the arena's floors stay in lockstep and its table fills, a
recording replays any decision with the ISM panel following, "Train from here" trains a
copy, bad input changes nothing, and nothing is ever written into a watched folder."""

from __future__ import annotations

import json
import time
from pathlib import Path

import numpy as np
import pytest
import yaml

from ism_lab.dashboard.commands import Command
from ism_lab.dashboard.ism_panel import compute_isms
from ism_lab.dashboard.server import Dashboard
from ism_lab.rl.runs import RunDir
from ism_lab.theatre.recording import load_recording
from tests.dashboard_helpers import dashboard_config, free_port, refused, settle, trainers_reported, wait_for
from tests.theatre_fixtures import fingerprint


@pytest.fixture(scope="module")
def watched(theatre_sweep, theatre_run):
    """The watched folders and their fingerprints before the dashboard opens them."""
    return [theatre_sweep, theatre_run], {p: fingerprint(p) for p in (theatre_sweep, theatre_run)}


@pytest.fixture(scope="module")
def dash(tmp_path_factory, watched):
    d = Dashboard(
        dashboard_config(tmp_path_factory.mktemp("theatre_dash")), host="127.0.0.1", port=free_port(), watch=watched[0]
    )
    d.start()
    yield d
    d.stop()


def key_of(d: Dashboard, name: str) -> str:
    return next(e.key for e in d.catalog if e.name == name)


def test_watch_lists_every_policy_and_plays_the_first_without_training(dash, theatre_sweep):
    s = dash.describe()
    names = [e.name for e in dash.catalog]
    # the sweep's trained runs and its baselines, the watched run, the built-in baselines
    assert {"open_local_seed0", "open_shared_seed0", "global_run", "random", "greedy"} <= set(names)
    assert any(n.startswith("greedy (") for n in names) and any(n.startswith("random (") for n in names)
    assert s["view"] == "watching" and s["watching"] == "open_local_seed0"  # the first policy of the first folder
    assert all(status == {} for status in s["trainers"].values()) and not dash.trainers.procs  # none started
    assert not dash.state.theatre.training_started
    assert "Not training" in dash.panels.status.content and dash.panels.pause.label == "Start training"
    # it plays: the watched world moves on, drawn in the scene
    decisions, frames = dash.watched.decisions, dash.scene.frames
    wait_for(
        lambda: dash.watched.decisions > decisions + 3 and dash.scene.frames > frames + 3,
        what="the watched world to play",
    )
    # the Runs tab shows every column the issue asks for: the numbers as columns, the
    # settings labelled under each name (so the table fits the panel), and what the scores mean
    table = dash.panels.runs.table.content
    for column in ("layout · mode", "steps", "final avg reward", "score"):
        assert f">{column}<" in table
    for setting in ("seed 0", "robots 4", "encoder cnn", "network 2x128", "occlusion off"):
        assert setting in table, setting
    assert "reward per robot per episode" in table and "per robot-episode" in table
    assert "open_shared_seed0" in table and "global_run" in table
    assert "Scene: watching" in dash.panels.scene_bar.info.content


def test_the_listing_filters_sorts_and_refuses_what_it_cannot_do(dash):
    dash.submit("runs_filter", mode="global")
    settle(dash)
    shown = [label for label in dash.panels.runs.labels]
    assert "global_run" in shown and "open_shared_seed0" not in shown
    assert "random" in shown  # a scripted policy plays in any mode
    dash.submit("runs_filter", mode=None)
    dash.submit("runs_sort", value="steps (most first)")
    settle(dash)
    steps = [e.steps for e in dash._listing() if e.steps is not None]
    assert steps == sorted(steps, reverse=True) and len(steps) >= 3
    before = dash.describe()["state"]
    assert "unknown mode 'telepathy'" in refused(dash, "runs_filter", mode="telepathy")
    assert "cannot sort by 'colour'" in refused(dash, "runs_sort", value="colour")
    assert "no policy 'run:/nowhere'" in refused(dash, "select_policy", key="run:/nowhere")
    assert "robots per floor must be a whole number from 1 to 16" in refused(dash, "watch_robots", value=40)
    assert "world seed must be a whole number" in refused(dash, "world_seed", value=-1)
    assert "scripted policy: there is nothing to train" in refused(dash, "train_from_here", key="scripted:greedy")
    assert "nothing is training yet" in refused(dash, "save")
    assert dash.describe()["state"] == before
    dash.submit("runs_sort", value="name")
    settle(dash)


def test_a_chosen_policy_plays_in_its_own_experiment_and_its_team_can_change(dash):
    dash.submit("play", key=key_of(dash, "global_run"))
    settle(dash)
    w = dash.watched
    assert dash.state.view == "watching" and w.player.name == "global_run"
    assert w.mode == "global" and w.n_robots == 3  # the run's own mode and team (theatre_fixtures.TRAIN_SET)
    assert w.env.world_cfg.episode_length == 50
    dash.submit("watch_robots", value=5)
    settle(dash)
    assert dash.watched.n_robots == 5 and dash.describe()["watched_robots"] == 5
    # the World tab's click tools edit the world on screen, not the training one
    training_packages = dash.live.snapshot()["packages"].copy()
    dash.submit("tool", value="package")
    dash.submit("click", origin=(10.0, -20.0, 80.0), direction=(0.0, 0.0, -1.0))
    settle(dash)
    assert np.min(np.linalg.norm(dash.watched.snapshot()["packages"] - [10.0, -20.0], axis=1)) < 1e-6
    assert np.array_equal(dash.live.snapshot()["packages"], training_packages)
    assert "the offline tool sets the training network" in refused(
        dash, "click", origin=(0.0, 0.0, 80.0), direction=(0.0, 0.0, -1.0), tool="offline"
    )
    # the scripted baselines are chosen the same way
    dash.submit("play", key="scripted:greedy")
    settle(dash)
    assert dash.watched.player.name == "greedy" and dash.watched.n_robots == 5
    dash.submit("watch_robots", value=4)
    dash.submit("play", key=key_of(dash, "open_local_seed0"))
    settle(dash)


def test_two_policies_compete_in_lockstep_and_the_results_table_fills(dash, tmp_path):
    assert "the arena needs two to 4 policies, 0 picked" in refused(dash, "arena_start")
    a, b = key_of(dash, "open_local_seed0"), key_of(dash, "open_shared_seed0")
    dash.submit("arena_add", key=a)
    dash.submit("arena_add", key=b)
    dash.submit("arena_start")
    dash.submit("speed", value=16.0)
    settle(dash)
    s = dash.describe()
    assert s["view"] == "arena" and s["arena"]["labels"] == ["open_local_seed0", "open_shared_seed0"]
    assert dash.arena_view.name_texts == ["open_local_seed0", "open_shared_seed0"]  # each name over its floor
    assert not dash.scene.visible and all(f.visible for f in dash.arena_view.floors[:2])
    assert "the arena's floors stay alike" in refused(
        dash, "click", origin=(60.0, 0.0, 80.0), direction=(0.0, 0.0, -1.0)
    )
    # the floors are built alike: the same robots' starts and items on both
    snaps = [f.env.snapshot(0) for f in dash.arena.floors]
    assert dash.arena.floors[0].env.seed == dash.arena.floors[1].env.seed
    assert len(snaps[0]["packages"]) == len(snaps[1]["packages"])
    # episodes of 50 decisions at 16x: rows come in, with an interval once there are two
    wait_for(lambda: len(dash.arena.results()) >= 4, timeout=120, what="two episodes on each floor")
    wait_for(lambda: "arena-results" in dash.panels.arena.results.content, what="the results table")
    summary = dash.arena.summary()
    assert all(row["episodes"] >= 2 and row["avg_reward_low"] is not None for row in summary)
    assert "Scoreboard" in dash.panels.arena.scoreboard.content
    for name in ("open_local_seed0", "open_shared_seed0"):
        assert name in dash.panels.arena.picks.content
    dash.submit("arena_export")
    settle(dash)
    folder = dash.last_arena_export
    assert folder.parent == dash.runs_root / "arena"
    data = json.loads((folder / "arena.json").read_text())
    assert [f["floor"] for f in data["floors"]] == ["open_local_seed0", "open_shared_seed0"] and data["results"]
    assert "| floor | episodes | average reward |" in (folder / "arena.md").read_text()
    # a fifth pick is refused and changes nothing
    for key in (a, b):
        dash.submit("arena_add", key=key)
    settle(dash)
    assert len(dash.state.theatre.arena) == 4
    assert "at most 4 policies" in refused(dash, "arena_add", key=a)
    assert len(dash.state.theatre.arena) == 4
    dash.submit("arena_clear")
    dash.submit("speed", value=1.0)
    dash.submit("arena_stop")
    settle(dash)
    assert dash.state.view == "watching" and dash.scene.visible and dash.arena_view.shown == 0


def test_an_episode_is_recorded_and_replayed_to_a_chosen_decision(dash):
    dash.submit("speed", value=8.0)
    dash.submit("record")
    settle(dash)
    assert dash.state.theatre.recording is not None
    wait_for(lambda: dash.recorder is not None and len(dash.recorder) > 40, what="40 recorded decisions")
    dash.submit("record")  # stop: saved under the runs folder
    dash.submit("speed", value=1.0)
    settle(dash)
    name = dash.state.theatre.recording_selected
    path = dash.runs_root / "recordings" / name
    rec = load_recording(path)
    assert len(rec) > 40 and rec.labels == ["open_local_seed0"]
    assert name in dash.panels.runs.recording.options
    dash.submit("replay")
    settle(dash)
    assert dash.state.view == "replay" and dash.describe()["replay"]["length"] == len(rec)
    assert dash.panels.replay_bar.folder.visible and not dash.panels.scene_bar.record.visible
    dash.submit("replay_seek", value=17)
    settle(dash)
    assert dash.replay.cursor.position == 17 and not dash.state.theatre.replay_playing
    wait_for(lambda: dash.isms_decision == 17, what="the ISM panel to show decision 17")
    frame = rec.frame(17)
    expected = compute_isms(frame, floor=dash.geom.floor, grid=dash.geom.grid, sensing=dash.geom.sensing)
    assert np.array_equal(dash.isms["global"], expected["global"])
    # and the scene draws that decision's robots
    wait_for(
        lambda: np.allclose(np.asarray(dash.scene.robots.handle.batched_positions)[:, :2], frame["robots"]),
        what="the scene to draw decision 17",
    )
    dash.submit("replay_forward")
    dash.submit("replay_forward")
    dash.submit("replay_back")
    settle(dash)
    assert dash.replay.cursor.position == 18
    assert f"{17 + 1:,} / {len(rec) - 1:,}" in dash.panels.scene_bar.info.content
    before = dash.replay.cursor.position
    assert "decision must be a whole number from 0 to" in refused(dash, "replay_seek", value=10_000)
    assert "replay speed must be one of" in refused(dash, "replay_speed", value=3.0)
    assert "this is a recording already" in refused(dash, "record")
    assert dash.replay.cursor.position == before
    # the Export tab films the recording on screen, whole
    dash.submit("video_format", value="gif")
    dash.submit("export_video")
    settle(dash)
    video = wait_for(lambda: dash.last_video, timeout=120, what="the video of the replay")
    from PIL import Image

    with Image.open(video) as gif:
        assert gif.n_frames == len(rec)
    dash.submit("video_format", value="mp4")
    dash.submit("replay_speed", value=16.0)
    dash.submit("replay_play")
    settle(dash)
    wait_for(
        lambda: dash.replay.cursor.position == len(rec) - 1 and not dash.state.theatre.replay_playing,
        what="the replay to play to its end and stop there",
    )
    dash.submit("replay_close")
    settle(dash)
    assert dash.state.view == "watching" and not dash.panels.replay_bar.folder.visible


def test_the_export_tab_films_what_is_on_screen(dash):
    from PIL import Image

    dash.last_video = None
    dash.submit("video_format", value="gif")
    dash.submit("video_length", value=12)
    dash.submit("export_video")  # the watched world: its next 12 decisions
    settle(dash)
    path = wait_for(lambda: dash.last_video, timeout=120, what="the video of the live world")
    assert path.parent == dash.runs_root / "videos" and path.suffix == ".gif"
    with Image.open(path) as gif:
        assert gif.n_frames == 13  # the start, then each decision
    before = dash.describe()["state"]["theatre"]
    assert "video length (decisions) must be a whole number from 1 to 3000" in refused(dash, "video_length", value=0)
    assert "video format must be one of mp4, gif" in refused(dash, "video_format", value="avi")
    assert dash.describe()["state"]["theatre"] == before
    dash.submit("video_format", value="mp4")
    settle(dash)


def test_a_bad_recording_is_refused_and_the_scene_stays(dash):
    bad = dash.runs_root / "recordings" / "broken.npz"
    bad.write_bytes(b"not a zip at all")
    dash.submit("rescan")  # the listing and the recordings
    settle(dash)
    assert (
        "broken.npz" in dash.panels.runs.recording.options and "unreadable" in dash.panels.runs.recordings_info.content
    )
    view = dash.state.view
    assert "is not a readable ism-lab recording" in refused(dash, "replay", name="broken.npz")
    assert "no recording picked" in refused(dash, "replay", name="nothing_here.npz")
    assert dash.state.view == view and dash.replay is None
    bad.unlink()


def test_start_training_starts_the_trainers_here_and_shows_them(dash):
    dash.submit("toggle_pause")  # the Train tab's button, "Start training" until then
    settle(dash)
    assert dash.state.theatre.training_started and dash.state.view == "training"
    info = dash.trainers.info["shared"]
    wait_for(lambda: info.status.get("steps", 0) > 0, timeout=120, what="the ISM-Shared trainer to train")
    assert Path(info.run_path).parent == dash.runs_root
    wait_for(
        lambda: dash.panels.pause.label == "Pause training" and "steps/s" in dash.panels.status.content,
        what="the Train tab to show training",
    )
    dash.submit("pause", value=True)
    settle(dash)


def test_train_from_here_trains_a_copy_and_leaves_the_watched_run_alone(dash, theatre_run):
    original_steps = json.loads((theatre_run / "summary.json").read_text())["steps"]
    dash.submit("train_from_here", key=key_of(dash, "global_run"))
    settle(dash)
    assert dash.state.theatre.training_started and dash.state.view == "training"
    assert dash.state.mode == "global" and dash.state.team_size == 3
    info = dash.trainers.info["global"]
    wait_for(
        lambda: info.status.get("steps", 0) > original_steps,
        timeout=120,
        what="the copy to train past the run's own steps",
    )
    run = Path(info.run_path)
    assert run.parent == dash.runs_root and run.name.startswith("global_run_continued")
    assert (run / "checkpoints").is_dir() and "copied from" in (run / "train.log").read_text()
    # the copy's own experiment: the run's world (episodes of 50) and seed (3), not the dashboard's
    config = yaml.safe_load((run / "config.yaml").read_text())
    assert config["world"]["episode_length"] == 50 and config["seed"] == 3 and dash.state.seed == 3
    # the checkpoint it started from stays, under a name the rotation of ckpt_*.pt leaves alone
    started = list((run / "checkpoints").glob("started_from_ckpt_*.pt"))
    assert len(started) == 1 and started[0] not in RunDir(run.name, run.parent).checkpoints()
    # the copy is in the listing now, as one of this dashboard's runs
    dash.submit("rescan")
    settle(dash)
    assert any(e.name == run.name for e in dash.catalog)


def test_nothing_was_written_into_a_watched_folder(dash, watched):
    settle(dash)
    trainers_reported(dash)  # every trainer has carried out what it was told
    for path, before in watched[1].items():
        assert fingerprint(path) == before, f"{path} changed"
    assert dash.errors == [] and dash._thread.is_alive()


def test_a_sweep_of_45_runs_is_listed_in_under_a_second(theatre_sweep, tmp_path):
    """A sweep output folder of 45 real runs (the fixture's run, its small files and its
    policy, 45 times), opened with --watch: the Runs tab's listing is rebuilt in < 1 s."""
    import os
    import shutil

    out = tmp_path / "sweep45"
    (out / "runs").mkdir(parents=True)
    shutil.copy(theatre_sweep / "sweep.json", out / "sweep.json")
    src = theatre_sweep / "runs" / "open_shared_seed0"
    for k in range(45):
        run = out / "runs" / f"open_shared_seed{k}"
        run.mkdir()
        for name in ("config.yaml", "summary.json", "eval.json", "policy.pt"):
            os.link(src / name, run / name)
    d = Dashboard(dashboard_config(tmp_path), host="127.0.0.1", port=free_port(), watch=[out])
    try:
        t0 = time.perf_counter()
        d._apply(Command("rescan", None, {}))  # what "Look for new runs" does: scan, sort, filter, draw
        took = time.perf_counter() - t0
        assert d.panels.runs.table.content.count("data-policy='open_shared_seed") == 45  # a row each
        assert len(d.panels.runs.policy.options) == 45 + 2  # and random, greedy
        assert took < 1.0, f"listing 45 runs took {took:.2f} s"
    finally:
        d.stop()


def test_serve_refuses_a_bad_watch_path_and_a_runs_folder_inside_a_watched_one(theatre_sweep, tmp_path, capsys):
    from ism_lab.cli import main

    assert main(["serve", "--watch", str(tmp_path / "nowhere"), "--port", str(free_port())]) == 2
    assert "no such folder" in capsys.readouterr().err
    (tmp_path / "not_a_run").mkdir()
    assert main(["serve", "--watch", str(tmp_path / "not_a_run"), "--port", str(free_port())]) == 2
    assert "neither a run folder" in capsys.readouterr().err
    assert (
        main(
            [
                "serve",
                "--watch",
                str(theatre_sweep),
                "--runs-dir",
                str(theatre_sweep / "mine"),
                "--port",
                str(free_port()),
            ]
        )
        == 2
    )
    assert "lies inside the watched folder" in capsys.readouterr().err
    assert not (theatre_sweep / "mine").exists()
