"""The per-mode trainer process, driven through its queues like the dashboard does:
real training (tiny config), weights and metrics out, live changes in, and the run
folder written so the ordinary commands can use it."""

import json
from pathlib import Path

import pytest

from ism_lab.config import load_experiment
from ism_lab.dashboard.trainer_process import TrainerProcess
from ism_lab.rl.runs import RunDir
from tests.dashboard_helpers import wait_for, write_tiny_experiment
from tests.process_helpers import alive, wait_gone


class Inbox:
    """Everything a trainer sent, in arrival order."""

    def __init__(self, proc: TrainerProcess):
        self.proc, self.log = proc, []

    def mark(self) -> int:
        self.log += self.proc.poll()
        return len(self.log)

    def wait(self, kind, pred=lambda m: True, since: int = 0, timeout=60.0):
        """The first `kind` message at or after position `since` that satisfies pred."""

        def found():
            self.mark()
            for k, m in self.log[since:]:
                assert k != "error", m
                if k == kind and pred(m):
                    return m
            return None

        return wait_for(found, timeout, what=f"a {kind!r} message")

    def statuses(self, n: int, since: int = 0, timeout=60.0) -> list[dict]:
        """The first n status messages at or after position `since`."""

        def found():
            self.mark()
            got = [m for k, m in self.log[since:] if k == "status"]
            return got[:n] if len(got) >= n else None

        return wait_for(found, timeout, what=f"{n} status messages")


@pytest.mark.parametrize("pipeline", ["sync", "async"])
def test_trainer_process_trains_and_takes_live_changes(tmp_path, pipeline):
    exp = load_experiment(write_tiny_experiment(tmp_path), overrides={"mode": "global", "ppo.pipeline": pipeline})
    proc = TrainerProcess(
        "global",
        {
            "experiment": exp.model_dump(mode="json"),
            "runs_root": str(tmp_path / "runs"),
            "weights_every_s": 0.0,
            "running": True,
        },
    )
    box = Inbox(proc)
    try:
        ready = box.wait("ready")
        run = Path(ready["run_path"])
        assert run.parent == tmp_path / "runs" and run.name.startswith("global_open_")

        # The trainer never loads the GUI stack.
        proc.send("probe")
        probe = box.wait("probe")
        assert "viser" not in probe["modules"] and "torch" in probe["modules"]

        row = box.wait("metrics")["row"]
        assert row["steps"] >= 512 and "avg_reward" in row
        first = box.wait("status")
        assert first["pipeline"] == pipeline and (first["collector_pid"] is not None) == (pipeline == "async")
        collectors = [first["collector_pid"]] if pipeline == "async" else []
        w = box.wait("weights", lambda m: m["steps"] > 0)
        assert w["spec"]["obs_dim"] == 808 and w["state"]["actor_head.weight"].shape == (11, 32)

        # A live change is applied between updates and recorded with its step.
        proc.send("configure", team_size=6)
        proc.send("event", kind="team_size", value=6)
        changed = box.wait("status", lambda m: m["team_size"] == 6)
        box.wait("status", lambda m: m["steps"] >= changed["steps"] + 768, since=box.mark())  # 6 x 4 x 32
        events = [json.loads(line) for line in (run / "events.jsonl").read_text().splitlines()]
        assert events[-1]["kind"] == "team_size" and events[-1]["value"] == 6 and events[-1]["step"] >= 512
        assert RunDir(run.name, root=run.parent).read_config()["world"]["n_robots"] == 6

        # Pause really stops the steps.
        proc.send("pause")
        paused = box.wait("status", lambda m: not m["running"], since=box.mark())
        # three more reports (one each 0.5 s), time for updates had it gone on training
        later = box.statuses(3, since=box.mark())
        assert [m["steps"] for m in later] == [paused["steps"]] * 3 and not any(m["running"] for m in later)
        proc.send("threads", n=2)
        assert box.wait("status", lambda m: m["threads"] == 2, since=box.mark())["steps"] == paused["steps"]
        proc.send("threads", n=1)

        at = box.mark()
        proc.send("save", client=7)
        saved = box.wait("checkpoints", lambda m: m["saved"], since=at)
        assert Path(saved["saved"]).is_file() and saved["saved"] in saved["items"]
        assert box.wait("notice", since=at)["client"] == 7

        at = box.mark()
        proc.send("new_run", seed=3)
        fresh = box.wait("status", lambda m: m["run"] != run.name, since=at)
        assert fresh["steps"] == 0 and box.wait("history", since=at)["rows"] == []
        if pipeline == "async":  # a new run, a new collector: the old one is gone
            assert fresh["collector_pid"] not in collectors and wait_gone(collectors[-1])
            collectors.append(fresh["collector_pid"])

        # Loading the saved checkpoint resumes the first run at its step.
        at = box.mark()
        proc.send("load", path=saved["saved"])
        back = box.wait("status", lambda m: m["run"] == run.name, since=at)
        assert back["steps"] == paused["steps"]
        if pipeline == "async":
            assert wait_gone(collectors[-1]) and alive(back["collector_pid"])
            collectors.append(back["collector_pid"])
        assert len(box.wait("history", since=at)["rows"]) >= 1

        at = box.mark()
        proc.send("load", path=str(run / "checkpoints" / "nope.pt"), client=1)
        assert box.wait("notice", lambda m: m.get("error"), since=at)["text"].startswith("checkpoint not found")
        at = box.mark()  # a browser names only the dashboard's own runs
        proc.send("load", path=str(tmp_path / "nope.pt"), client=1)
        assert (
            "the dashboard loads only its own runs' checkpoints"
            in box.wait("notice", lambda m: m.get("error"), since=at)["text"]
        )

        # Resume goes on from the loaded step (with pause, threads, ... every trainer command was sent).
        proc.send("threads", n=2)  # and an async collector takes the threads it is given ("Train all modes")
        proc.send("resume")
        on = box.wait("status", lambda m: m["running"] and m["steps"] > back["steps"], since=box.mark())
        assert on["threads"] == 2 and on["collector_threads"] == (2 if pipeline == "async" else None)
        assert proc.alive
    finally:
        proc.stop()
    assert not proc.alive
    assert not any(alive(pid) for pid in collectors)  # no collector outlives its trainer
    # Stopping keeps what was learned, as `ism-lab train` does on Ctrl+C.
    second = RunDir(run.name, root=run.parent)
    assert second.checkpoints() and second.read_summary()["status"] == "stopped"


def test_live_changes_free_the_old_worlds_at_once(tmp_path):
    """Hours of team-size and layout changes must not pile up old worlds: each rebuild
    frees the previous batch right away, down to its pymunk bodies (they sit in
    reference cycles that Python's collector would reach only much later; the soak
    measured 110 MB of trainer growth over 40 changes before this)."""
    import weakref

    from ism_lab.dashboard.training_session import TrainingSession

    session = TrainingSession(load_experiment(write_tiny_experiment(tmp_path)), tmp_path / "runs")
    session.update()
    for change in ({"team_size": 3}, {"layout": "office"}, {"team_size": 6, "layout": "simple_walls"}):
        old = [weakref.ref(x) for x in (session.env, session.trainer.buf, session.env.world.physics.bodies[0][0])]
        session.configure(**change)
        assert [r() for r in old] == [None, None, None], change
        session.update()
    assert (session.cfg.world.n_robots, session.cfg.layout) == (6, "simple_walls")
    session.close("stopped")


def test_a_network_or_occlusion_change_reaches_the_training_worlds(tmp_path):
    """The trainer's worlds take the new network and view in place (the episodes go on);
    a bad one, or one that does not fit the team, is refused and changes nothing; with a
    new team, the network comes in the same rebuild."""
    import pytest

    from ism_lab.config import CommConfig
    from ism_lab.dashboard.training_session import TrainingSession
    from ism_lab.errors import UserError

    session = TrainingSession(load_experiment(write_tiny_experiment(tmp_path)), tmp_path / "runs")
    session.update()
    env, clock = session.env, session.env.world.t.copy()
    assert env.hub is None and not env.world_cfg.sensing.occlusion
    lossy = {"drop": 0.4, "delay": 3, "offline": [2], "broadcast_drop": 0.1, "max_age": 50}
    session.configure(comm=lossy, occlusion=True)
    assert session.env is env and (env.world.t == clock).all() and clock.any()  # same worlds, not reset
    assert env.comm == CommConfig(**lossy) and env.hub is not None and env.hub.comm.delay == 3
    assert env.world_cfg.sensing.occlusion and env.sensor.walls is not None
    session.update()
    config = RunDir(session.run.name, root=session.root).read_config()
    assert config["comm"] == lossy and config["world"]["sensing"]["occlusion"] is True

    for bad, needle in (({**lossy, "drop": 2}, "comm"), ({**lossy, "offline": [7]}, "robot 7")):
        with pytest.raises(UserError, match=needle):
            session.configure(comm=bad, occlusion=False)
        assert session.env is env and env.comm == CommConfig(**lossy) and env.world_cfg.sensing.occlusion
    with pytest.raises(UserError, match="robot 2"):
        session.configure(team_size=2, comm=lossy)  # a network that names a robot the new team lacks
    assert session.cfg.world.n_robots == 4 and session.env is env
    # a smaller team alone: robot 2 leaves and takes its offline mark with it
    session.configure(team_size=2)
    assert session.env.n_robots == 2 and session.env.comm.offline == [] and session.cfg.comm.offline == []

    session.configure(team_size=2, comm={**lossy, "offline": [1]})
    assert session.env.n_robots == 2 and session.env.comm.offline == [1] and session.env.hub.N == 2
    assert session.env.world_cfg.sensing.occlusion  # kept through the rebuild
    session.update()
    session.close("stopped")
