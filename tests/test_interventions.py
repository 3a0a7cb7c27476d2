"""Interventions in the training worlds: edits over a whole batch (env/batch_edits.py),
schedules (interventions/schedule.py) run by `ism-lab train --schedule`, their bad
input, a resumed run, and `ism-lab schedule --from-run`'s round trip."""

import json
from pathlib import Path

import numpy as np
import pytest
import yaml

from ism_lab.cli import main
from ism_lab.config import ISMConfig, WorldConfig, load_experiment
from ism_lab.env import BatchEnv
from ism_lab.errors import UserError
from ism_lab.interventions.changes import parse_change
from ism_lab.interventions.schedule import load_schedule, parse_schedule
from ism_lab.layouts import load_layout
from ism_lab.report.training_curve import change_marks, plot_training_curve
from ism_lab.rl.ppo import train
from ism_lab.rl.runs import RunDir
from ism_lab.rl.trainer import Trainer

# 2 robots x 4 worlds x 32 steps: one update is 256 agent steps
TINY = {
    "world.n_robots": 2,
    "mode": "shared",
    "world.episode_length": 100,
    "ppo.n_envs": 4,
    "ppo.time_horizon": 32,
    "ppo.batch_size": 128,
    "ppo.summary_freq": 256,
    "ppo.checkpoint_interval": 256,
    "ppo.max_steps": 1024,
}
TINY_ARGS = ["--robots", "2", "--mode", "shared", "--steps", "1024", "--quiet"] + [
    a for k, v in TINY.items() if k.startswith("ppo.") and k != "ppo.max_steps" for a in ("--set", f"{k}={v}")
]


@pytest.fixture
def in_tmp(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    return tmp_path


def batch(n_envs=6, layout="office"):
    env = BatchEnv(WorldConfig(), ISMConfig(), layout=layout, mode="shared", n_envs=n_envs, n_robots=3, seed=3)
    env.reset()
    return env


def wall_point(env) -> tuple[float, float]:
    a, b = np.asarray(env.layout.walls[-1], float)  # a wall's two ends
    return float((a[0] + b[0]) / 2), float((a[1] + b[1]) / 2)


def items_at(env, kind, xy) -> np.ndarray:
    slots = env.world.packages if kind == "package" else env.world.trash
    near = np.linalg.norm(slots.pos - np.asarray(xy), axis=2) < 1e-9
    return (near & slots.alive).any(axis=1)  # (E,) whether world e has one there


# -- the batch edits ----------------------------------------------------------------------


def test_a_placement_lands_at_the_same_position_in_every_free_world_and_skips_the_taken():
    env = batch()
    xy = (1.5, -2.5)
    assert env.layout.is_free(np.array([xy]), 1.0)[0]
    # a robot stands on the spot in worlds 1 and 4
    for e in (1, 4):
        env.place_robot(e, 0, xy)
    landed = env.place_everywhere("package", xy)
    assert (landed.worlds, landed.skipped) == (4, 2)
    assert "4 of 6 worlds (2 skipped: a robot stood there)" in landed.words()
    np.testing.assert_array_equal(items_at(env, "package", xy), [True, False, True, True, False, True])
    obs = env.observe()  # the robots see it at the next decision
    assert np.isfinite(obs).all()


def test_a_placement_in_a_wall_or_off_the_floor_changes_no_world():
    env = batch()
    before = (env.world.packages.pos.copy(), env.world.packages.alive.copy())
    wx, wy = wall_point(env)
    with pytest.raises(UserError, match=rf"\({wx:.1f}, {wy:.1f}\) is inside or too close to a wall"):
        env.place_everywhere("package", (wx, wy))
    with pytest.raises(UserError, match="outside the floor"):
        env.place_everywhere("trash", (70.0, 0.0))
    np.testing.assert_array_equal(env.world.packages.pos, before[0])
    np.testing.assert_array_equal(env.world.packages.alive, before[1])


def test_remove_nearest_and_respawn_act_in_every_world():
    env = batch()
    xy = (3.0, 3.0)
    alive = env.world.trash.alive.sum(axis=1)
    landed = env.remove_nearest_everywhere("trash", xy)
    assert landed.worlds == env.n_envs and landed.skipped == 0
    np.testing.assert_array_equal(env.world.trash.alive.sum(axis=1), alive - 1)
    before = env.world.packages.pos.copy()
    assert env.respawn_everywhere().worlds == env.n_envs
    moved = ~np.isclose(env.world.packages.pos, before).all(axis=2) & env.world.packages.alive
    assert moved.any(axis=1).all()


def test_a_robot_placed_where_another_stands_stays_where_it_was_in_that_world():
    env = batch(n_envs=3)
    xy = (1.5, -2.5)
    env.place_robot(2, 0, xy)
    landed = env.place_robot_everywhere(2, xy)
    assert (landed.worlds, landed.skipped) == (2, 1)
    pos = env.world.robots.pos
    np.testing.assert_allclose(pos[:2, 2], [xy, xy])
    assert not np.allclose(pos[2, 2], xy)


# -- a change in a trainer's worlds ---------------------------------------------------------


def tiny_trainer(tmp, **extra):
    cfg = load_experiment(None, overrides={**TINY, **extra})
    run = RunDir("t", root=tmp)
    run.create(cfg.model_dump(mode="json"))
    return Trainer(cfg, run)


def test_a_placement_reaches_the_trainers_next_rollout(tmp_path):
    trainer = tiny_trainer(tmp_path)
    event = trainer.apply(parse_change({"kind": "place", "object": "package", "x": 2.0, "y": 1.0}))
    assert event["worlds"] + event["skipped"] == trainer.n_envs and event["worlds"] > 0
    assert items_at(trainer.env, "package", (2.0, 1.0)).sum() == event["worlds"]
    # a robot placed: the team grows by one in every world, the new robot at the spot
    trainer.apply(parse_change({"kind": "place", "object": "robot", "x": -1.0, "y": 1.0}))
    assert trainer.env.n_robots == 3 and trainer.cfg.world.n_robots == 3
    assert (np.linalg.norm(trainer.env.world.robots.pos[:, 2] - [-1.0, 1.0], axis=1) < 1e-6).any()
    batch_ = trainer.collect()  # the next rollout has the new team
    assert batch_.buf.obs.shape[1] == trainer.n_envs * 3
    trainer.close("stopped")


def test_an_async_trainers_collector_takes_the_edit_and_the_next_batch_follows_it(tmp_path):
    trainer = tiny_trainer(tmp_path, **{"ppo.pipeline": "async"})
    try:
        trainer.learn(trainer.collect())  # a buffer in flight, collected before the change
        event = trainer.apply(parse_change({"kind": "place", "object": "robot", "x": -1.0, "y": 1.0}))
        # the collector process's worlds took it (the learner keeps one world for the shapes)
        assert event["worlds"] + event["skipped"] == trainer.n_envs and event["worlds"] > 0
        assert trainer.pipeline.worlds()["n_robots"] == 3
        event = trainer.apply(parse_change({"kind": "respawn_items"}))
        assert event["worlds"] == trainer.n_envs
        batch_ = trainer.collect()  # not the one in flight: collected by the new team
        assert batch_.buf.obs.shape[1] == trainer.n_envs * 3
    finally:
        trainer.close("stopped")


def test_a_refused_change_leaves_the_trainer_as_it_was(tmp_path):
    trainer = tiny_trainer(tmp_path, layout="office")
    pos = trainer.env.world.packages.pos.copy()
    wall = wall_point(trainer.env)
    with pytest.raises(UserError, match="inside or too close to a wall"):
        trainer.apply(parse_change({"kind": "place", "object": "robot", "x": wall[0], "y": wall[1]}))
    with pytest.raises(UserError, match="no robot 5"):
        trainer.apply(parse_change({"kind": "offline", "robot": 5}))
    assert trainer.env.n_robots == 2 and trainer.cfg.world.n_robots == 2 and not trainer.cfg.comm.offline
    np.testing.assert_array_equal(trainer.env.world.packages.pos, pos)
    trainer.close("stopped")


# -- schedules: bad input ---------------------------------------------------------------------

BAD = [
    ("{kind: teleport}", 4, "unknown change 'teleport'; the changes are: team_size, layout"),
    ("{kind: team_size, value: 0}", 4, "change.value: Input should be greater than or equal to 1"),
    ("{kind: offline, robot: 7}", 3, "no robot 7: the team has 2 robots"),
    ("{kind: remove, object: robot, robot: 2}", 3, "no robot 2"),
    ("{kind: layout, value: nowhere}", 3, "unknown layout 'nowhere'"),
    ("{kind: place, object: package, x: 80, y: 0}", 3, "outside the floor"),
    ("{kind: comm, dorp: 0.2}", 4, "change.dorp: unknown key"),
]


@pytest.mark.parametrize("change,line,message", BAD)
def test_a_bad_schedule_is_one_message_naming_its_line_and_no_run_folder(in_tmp, capsys, change, line, message):
    Path("s.yaml").write_text(f"- step: 0\n  change: {{kind: respawn_items}}\n- step: 100\n  change: {change}\n")
    assert main(["train", "--schedule", "s.yaml", "--run-dir", "runs/bad", *TINY_ARGS]) == 2
    err = capsys.readouterr().err
    assert err.startswith(f"ism-lab train: error: s.yaml:{line}: entry 1") and message in err, err
    assert not Path("runs/bad").exists()


def test_schedule_positions_in_a_wall_a_step_past_the_budget_and_a_robot_the_team_lost(in_tmp, capsys):
    cfg = load_experiment(None, overrides={**TINY, "layout": "office"})
    env = BatchEnv(cfg.world, cfg.ism, layout="office", n_envs=1, n_robots=2)
    wx, wy = wall_point(env)
    text = f"- step: 0\n  change:\n    kind: place\n    object: trash\n    x: {wx}\n    y: {wy}\n"
    with pytest.raises(UserError, match=r"s:1: entry 0: place at step 0: cannot place a trash .* wall"):
        parse_schedule(text, "s").check(cfg)
    with pytest.raises(UserError, match="step 2,000 is past the run's budget of 1,024 steps"):
        parse_schedule("- {step: 2000, change: {kind: respawn_items}}", "s").check(cfg)
    # robot 1 is gone after the team shrinks to 1, so taking it offline later is refused
    text = "- {step: 0, change: {kind: team_size, value: 1}}\n- {step: 10, change: {kind: offline, robot: 1}}\n"
    with pytest.raises(UserError, match="s:2: entry 1: offline at step 10: no robot 1: the team has 1 robots"):
        parse_schedule(text, "s").check(cfg)


# -- schedules: training, resume, round trip ---------------------------------------------------

SCHEDULE = """\
- step: 0
  change: {kind: place, object: package, x: 2.0, y: 1.0}
- step: 300
  change: {kind: comm, drop: 0.25}
- step: 600
  change: {kind: team_size, value: 3}
- step: 700
  change: {kind: offline, robot: 2}
"""


def landed(run):
    return [(e["entry"], e["step"], e["kind"]) for e in run.read_events() if e.get("source") == "schedule"]


def test_train_with_a_schedule_records_each_change_where_it_landed(in_tmp):
    Path("s.yaml").write_text(SCHEDULE)
    assert main(["train", "--schedule", "s.yaml", "--run-dir", "runs/s", *TINY_ARGS]) == 0
    run = RunDir.from_cli("runs/s")
    # each at the first update boundary at or past its step, before that rollout
    assert landed(run) == [(0, 0, "place"), (1, 512, "comm"), (2, 768, "team_size"), (3, 768, "offline")]
    cfg = yaml.safe_load(run.config_path.read_text())
    assert cfg["world"]["n_robots"] == 3 and cfg["comm"]["drop"] == 0.25 and cfg["comm"]["offline"] == [2]
    assert (run.path / "schedule.yaml").is_file()
    # the round trip: the schedule the run made is the schedule it ran
    assert main(["schedule", "--from-run", "runs/s", "--out", "back.yaml"]) == 0
    assert load_schedule("back.yaml").to_yaml() == load_schedule("s.yaml").to_yaml()
    # TensorBoard has a text per change
    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

    acc = EventAccumulator(str(run.path), size_guidance={"tensors": 0})
    acc.Reload()
    assert len(acc.Tensors("changes/text_summary")) == 4
    # and the run's curve marks each, with its words
    marks = change_marks(run.path)
    assert marks == [(0, "place package (2, 1)"), (512, "comm drop=0.25"), (768, "team 3"), (768, "robot 2 offline")]
    assert plot_training_curve(run.metrics_csv, in_tmp / "curve.png", episode_length=100).read_bytes()[:4] == b"\x89PNG"
    # the Runs tab lists them with the run
    from ism_lab.dashboard.runs_tab import details_markdown
    from ism_lab.theatre.catalog import scan_path

    details = details_markdown(scan_path(run.path)[0])
    assert "changes while it trained: 0: place package (2, 1); 512: comm drop=0.25; 768: team 3" in details


def test_a_resumed_run_makes_only_the_changes_after_its_checkpoint(in_tmp):
    sched = parse_schedule(SCHEDULE, "s.yaml")
    cfg = load_experiment(None, overrides=TINY)
    run = RunDir("r")
    run.create(cfg.model_dump(mode="json"))
    sched.write(run.path / "schedule.yaml")
    stopped = train(cfg, run, progress=False, stop_at=512, schedule=sched)
    assert stopped["steps"] == 512 and landed(run) == [(0, 0, "place"), (1, 512, "comm")]
    # a crash after the checkpoint: config.yaml says more than the checkpoint saw
    after = yaml.safe_load(run.config_path.read_text())
    run.write_config({**after, "world": {**after["world"], "n_robots": 5}})
    assert main(["train", "--run-dir", "runs/r", "--resume", "--quiet"]) == 0
    assert landed(run) == [(0, 0, "place"), (1, 512, "comm"), (2, 768, "team_size"), (3, 768, "offline")]
    assert json.loads(run.summary_path.read_text())["n_robots"] == 3  # from the checkpoint's 2, not the 5
    assert "resumed from ckpt_000000000512.pt" in (run.path / "train.log").read_text()


@pytest.mark.parametrize("pipeline", ["sync", "async"])
def test_a_resumed_run_and_a_new_team_go_on_at_the_worlds_time(tmp_path, pipeline):
    """A changing office's doors follow the training worlds' clock through a resume and
    through a rebuild for a new team: a door closed at decisions 250..499 is closed there
    whatever happened to the run in between (its clock used to start again at 0)."""
    layout = load_layout("office_doors")
    trainer = tiny_trainer(tmp_path, layout="office_doors", **{"ppo.pipeline": pipeline})
    for _ in range(9):  # 9 updates of 32 decisions: the worlds are at decision 288, the door closed
        trainer.learn(trainer.collect())
    assert trainer.counters.clock == 288
    trainer.close("stopped")
    run = RunDir("t", root=tmp_path)
    cfg = load_experiment(None, overrides={**TINY, "layout": "office_doors", "ppo.pipeline": pipeline})
    resumed = Trainer(cfg, run, checkpoint=run.load_last_checkpoint())
    try:

        def worlds_clock() -> int:
            return resumed.pipeline.worlds()["clock"] if pipeline == "async" else resumed.env.clock

        assert worlds_clock() == 288
        assert np.array_equal(resumed.env.snapshot()["walls"], layout.at(288).walls)  # the door stands closed
        resumed.learn(resumed.collect())
        assert resumed.counters.clock == 320
        resumed.apply(parse_change({"kind": "team_size", "value": 3}))  # new worlds, the same time
        assert worlds_clock() == 320
        resumed.learn(resumed.collect())
        assert resumed.counters.clock == 352
    finally:
        resumed.close("stopped")


def test_resume_refuses_another_schedule(in_tmp, capsys):
    Path("s.yaml").write_text(SCHEDULE)
    Path("t.yaml").write_text("- {step: 0, change: {kind: respawn_items}}\n")
    assert main(["train", "--schedule", "s.yaml", "--run-dir", "runs/s", *TINY_ARGS]) == 0
    assert main(["train", "--run-dir", "runs/s", "--resume", "--schedule", "t.yaml", "--quiet"]) == 2
    assert "a resumed run keeps the schedule it started with" in capsys.readouterr().err


# -- a schedule as a sweep's factor -------------------------------------------------------------


def test_a_sweep_trains_every_trial_with_its_schedule_and_keeps_the_two_apart(in_tmp, capsys):
    from ism_lab.sweep.config import load_sweep
    from ism_lab.sweep.plan import plan
    from tests.sweep_helpers import EVAL_STEPS

    Path("s.yaml").write_text(
        "- {step: 0, change: {kind: respawn_items}}\n- {step: 1024, change: {kind: team_size, value: 3}}\n"
    )
    Path("bad.yaml").write_text("- {step: 0, change: {kind: offline, robot: 9}}\n")
    one = ["--quick", "--layouts", "open", "--modes", "local", "--seeds", "1", "--cpus", "1"]
    assert main(["reproduce", *one, "--schedule", "bad.yaml", "--out", "bad"]) == 2
    assert "bad.yaml:1: entry 0: offline at step 0: no robot 9" in capsys.readouterr().err
    assert not Path("bad").exists()

    assert main(["reproduce", *one, "--schedule", "s.yaml", "--out", "with", *EVAL_STEPS]) == 0
    run = RunDir.from_cli("with/runs/open_local_seed0")
    assert [(e["kind"], e["step"]) for e in run.read_events()] == [("respawn_items", 0), ("team_size", 1024)]
    assert load_schedule(run.path / "schedule.yaml").to_yaml() == load_schedule("s.yaml").to_yaml()
    described = json.loads(Path("with/sweep.json").read_text())
    assert [e["change"]["kind"] for e in described["schedule"]] == ["respawn_items", "team_size"]
    from ism_lab.report.figures import schedule_marks

    assert schedule_marks(described) == [(0, "respawn all items"), (1024, "team 3")]  # Fig. 3's lines
    assert Path("with/figures/fig3_training_curves.png").is_file()
    # the same sweep without the schedule is another trial: not continued from these folders
    without = load_sweep(quick=True, layouts=["open"], modes=["local"], seeds=1)
    with pytest.raises(UserError, match="another config \\(its schedule of changes\\)"):
        plan(without, Path("with"))
    # and the same sweep again finds its trial done, though config.yaml followed the changes
    again = load_sweep(quick=True, layouts=["open"], modes=["local"], seeds=1, eval_steps=100, schedule="s.yaml")
    assert {t.name: t.action for t in plan(again, Path("with"))}["open_local_seed0"] == "skip"


def test_a_finished_dashboard_run_refuses_a_change_and_keeps_going(tmp_path):
    from ism_lab.dashboard.training_session import TrainingSession

    cfg = load_experiment(None, overrides={**TINY, "ppo.max_steps": 256})
    session = TrainingSession(cfg, tmp_path / "runs")
    event, setting = session.apply_change({"kind": "respawn_items"}, target="training")
    assert event["target"] == "training" and event["step"] == 0 and event["worlds"] == 4
    assert setting == {}  # the team, layout, network and occlusion are as they were
    session.update()
    assert session.completed and session.trainer.closed
    with pytest.raises(UserError, match="has finished its training \\(256 steps\\)"):
        session.apply_change({"kind": "respawn_items"}, target="training")
    assert [e["kind"] for e in session.run.read_events()] == ["respawn_items"]
