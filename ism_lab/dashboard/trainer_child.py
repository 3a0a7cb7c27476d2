"""The trainer process's side of the queues: one mode's TrainingSession, trained between
the commands the dashboard sends, with a table from each `TrainerCommand` to what it does.

Runs in the trainer process (`trainer_process.py` starts it): imports neither viser nor
the GUI modules.
"""

from __future__ import annotations

import os
import queue
import sys
import time
import traceback
from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING

import torch

from ism_lab.config import ExperimentConfig
from ism_lab.dashboard.trainer_messages import TrainerCommand, TrainerMessage, trainer_message
from ism_lab.dashboard.training_session import TrainingSession
from ism_lab.errors import UserError
from ism_lab.interventions.changes import describe_event
from ism_lab.interventions.schedule import parse_schedule
from ism_lab.rl.trainer import set_threads

if TYPE_CHECKING:
    import multiprocessing.queues

STATUS_EVERY_S = 0.5


class TrainerChild:
    session: TrainingSession
    messages: multiprocessing.queues.Queue  # the multiprocessing queue to the dashboard
    running: bool  # training between commands (else paused)
    handled: int  # commands taken so far (the dashboard's `InFlight` counts those it sent)
    weights_every: float  # seconds between two weight messages for the live world

    @classmethod
    def start(cls, spec: dict, messages) -> "TrainerChild | None":
        """Build the session from the spawn spec and say hello; None (after an error
        message) if it cannot be built."""
        child = cls.__new__(cls)
        child.messages = messages
        try:
            cfg = ExperimentConfig.model_validate(spec["experiment"])
            set_threads(spec.get("threads") or cfg.ppo.torch_threads)
            child.session = TrainingSession(cfg, Path(spec["runs_root"]), resume=spec.get("resume"))
        except Exception as exc:  # noqa: BLE001 - reported to the GUI, the process ends
            child.send(TrainerMessage.ERROR, text=f"{type(exc).__name__}: {exc}", trace=traceback.format_exc())
            return None
        child.running = bool(spec.get("running", True))
        child.handled = 0
        child.weights_every = float(spec.get("weights_every_s", 2.0))
        child.send(TrainerMessage.READY, run=child.session.run.name, run_path=str(child.session.run.path))
        child.weights()
        child.status()
        child.checkpoints()
        return child

    # -- messages to the dashboard --------------------------------------------------------
    def send(self, kind: TrainerMessage, **payload) -> None:
        self.messages.put((trainer_message(kind).value, payload))

    def notice(self, client, text: str, error: bool = False) -> None:
        self.send(TrainerMessage.NOTICE, client=client, text=text, **({"error": True} if error else {}))

    def status(self) -> None:
        s, c = self.session, self.session.counters
        self.send(
            TrainerMessage.STATUS,
            steps=c.steps,
            wall_time=c.wall_time,
            episodes_total=s.episodes_total,
            steps_per_s=c.steps / c.wall_time if c.wall_time > 0 else None,
            running=self.running and not s.completed,
            completed=s.completed,
            run=s.run.name,
            run_path=str(s.run.path),
            team_size=s.cfg.world.n_robots,
            layout=s.cfg.layout,
            threads=torch.get_num_threads(),
            pipeline=s.cfg.ppo.pipeline,
            # async: the collector process and the threads it last collected with
            collector_pid=s.trainer.pipeline.collector_pid,
            collector_threads=getattr(s.trainer.pipeline, "collector_threads", None),
            # what the training worlds run with (not just the config): tests and the GUI read it
            comm=s.env.comm.model_dump(mode="json"),
            occlusion=s.env.world_cfg.sensing.occlusion,
            hub=s.env.hub is not None,
            handled=self.handled,  # the commands taken so far (trainer_process.InFlight)
            setting=s.trainer.setting(),  # the dashboard's state for this mode follows it
        )

    def checkpoints(self, saved: Path | None = None) -> None:
        items = [str(p) for p in self.session.checkpoints()]
        self.send(TrainerMessage.CHECKPOINTS, items=items, saved=str(saved) if saved else None)

    def history(self) -> None:
        self.send(TrainerMessage.HISTORY, rows=self.session.run.read_metrics())

    def weights(self) -> None:
        self.send(TrainerMessage.WEIGHTS, **self.session.weights())

    # -- the commands (HANDLERS below) ----------------------------------------------------
    def pause(self, client) -> None:
        self.running = False

    def resume(self, client) -> None:
        if not self.running:
            self.session.resume_clock()
        self.running = True

    def configure(self, client, **changes) -> None:
        self.session.configure(**changes)

    def record_event(self, client, **event) -> None:
        self.session.record_event(event)

    def change(self, client, change: dict, **extra) -> None:
        """An intervention in the training worlds; the browser hears where it landed."""
        self.changed(client, *self.session.apply_change(change, **extra))

    def changed(self, client, event: dict, setting: dict) -> None:
        """A change landed: its event, its words, and the part of the trainer's setting it
        changed (`Trainer.land`), which the dashboard's state adopts for this mode, with
        the commands taken so far (`trainer_process.InFlight`)."""
        self.send(
            TrainerMessage.CHANGED,
            client=client,
            event=event,
            text=describe_event(event),
            setting=setting,
            handled=self.handled,
        )

    def play_schedule(self, client, text: str, source: str = "schedule") -> None:
        schedule = parse_schedule(text, source)
        self.session.play_schedule(schedule)
        self.notice(client, f"{self.session.cfg.mode}: playing {source} ({len(schedule)} changes)")

    def set_threads(self, client, n) -> None:
        self.session.trainer.set_threads(n)  # both sides of an async run

    def new_run(self, client, seed=0) -> None:
        self.session.new_run(int(seed))
        self.history()
        self.weights()
        self.notice(client, f"New run {self.session.run.name}")

    def save(self, client) -> None:
        path = self.session.save_checkpoint()
        self.checkpoints(path)
        self.notice(client, f"Saved {path.parent.parent.name}/{path.name}")

    def load(self, client, path) -> None:
        run = self.session.load_checkpoint(path)
        self.history()
        self.weights()
        self.checkpoints()
        self.notice(
            client, f"Loaded {Path(path).name}: run {run.name} continues at {self.session.counters.steps} steps"
        )

    def probe(self, client) -> None:
        self.send(
            TrainerMessage.PROBE,
            client=client,
            modules=sorted(m for m in ("viser", "pymunk", "torch") if m in sys.modules),
        )

    def handle(self, kind: str, args: dict) -> bool:
        """Apply one command; False means stop the process."""
        command = TrainerCommand(kind)
        self.handled += 1
        if command is TrainerCommand.STOP:
            return False
        client = args.pop("client", None)
        try:
            HANDLERS[command](self, client, **args)
            self.status()
        except UserError as exc:
            self.notice(client, str(exc), error=True)
        return True

    # -- the loop -------------------------------------------------------------------------
    def run(self, commands, parent: int) -> None:
        """Train between commands until told to stop (or the server is gone)."""
        s = self.session
        last_weights = last_status = 0.0
        try:
            alive = True
            while alive:
                idle = not self.running or s.completed
                try:
                    # Block while there is nothing to train; otherwise just look.
                    item = commands.get(timeout=0.25) if idle else commands.get_nowait()
                except queue.Empty:
                    item = None
                while item is not None and alive:
                    alive = self.handle(*item)
                    try:
                        item = commands.get_nowait()
                    except queue.Empty:
                        item = None
                if not alive:
                    break
                if os.getppid() != parent:
                    # The server died without stopping us (kill -9): keep what was learned
                    # and go. Nobody reads our messages any more, so do not wait at exit for
                    # them to be flushed (a full pipe would hold this process forever).
                    self.messages.cancel_join_thread()
                    s.close("stopped")
                    return
                now = time.monotonic()
                if self.running and not s.completed:
                    row = s.update()
                    if row is not None:
                        self.send(TrainerMessage.METRICS, row=row)
                    for event, setting in s.trainer.landed:  # a schedule's changes that landed in this update
                        self.changed(None, event, setting)
                    s.trainer.landed.clear()
                    if s.completed:
                        self.notice(
                            None,
                            f"{s.cfg.mode}: reached {s.counters.steps} steps; training finished "
                            "(start a new run to go on)",
                        )
                        self.checkpoints()
                    now = time.monotonic()
                    if now - last_weights >= self.weights_every:
                        self.weights()
                        last_weights = now
                if now - last_status >= STATUS_EVERY_S:
                    self.status()
                    last_status = now
            s.close("stopped")
            self.status()
        except Exception as exc:  # noqa: BLE001
            self.send(TrainerMessage.ERROR, text=f"{type(exc).__name__}: {exc}", trace=traceback.format_exc())


# Every command a trainer takes, to the method that carries it out (STOP ends the loop).
HANDLERS: dict[TrainerCommand, Callable[..., None]] = {
    TrainerCommand.PAUSE: TrainerChild.pause,
    TrainerCommand.RESUME: TrainerChild.resume,
    TrainerCommand.CONFIGURE: TrainerChild.configure,
    TrainerCommand.NEW_RUN: TrainerChild.new_run,
    TrainerCommand.SAVE: TrainerChild.save,
    TrainerCommand.LOAD: TrainerChild.load,
    TrainerCommand.EVENT: TrainerChild.record_event,
    TrainerCommand.CHANGE: TrainerChild.change,
    TrainerCommand.SCHEDULE: TrainerChild.play_schedule,
    TrainerCommand.THREADS: TrainerChild.set_threads,
    TrainerCommand.PROBE: TrainerChild.probe,
}
