"""A mode's trainer in its own process, so training and the GUI never share a Python
interpreter (no GIL contention, and a trainer crash cannot take the server down).

    dashboard --commands--> trainer      pause, resume, configure, new_run, save, load,
                                         event, threads, probe, stop
    dashboard <--messages-- trainer      ready, status, metrics, weights, history,
                                         checkpoints, notice, probe, error

Both directions are multiprocessing queues of (kind, dict) tuples; everything in them
is plain Python and numpy. The kinds are the names in `trainer_messages.py`, which
both sides check before putting one on a queue. The child imports neither viser nor the GUI modules.

A trainer never outlives its server, however the server ends (Ctrl+C, SIGTERM, SIGKILL
at any moment, even before the trainer is up): a watchdog thread in the child sees the
server go and makes sure the process ends (see `_watch_parent`).
"""

from __future__ import annotations

import multiprocessing as mp
import os
import queue
import threading
import time
import traceback
from pathlib import Path

from ism_lab.dashboard.trainer_messages import TrainerCommand, TrainerMessage, trainer_command, trainer_message

STATUS_EVERY_S = 0.5
PARENT_POLL_S = 0.2      # how often the watchdog looks for the server
ORPHAN_GRACE_S = 60.0    # time an orphaned trainer gets to save its checkpoint and go


def _watch_parent(parent: int, messages, finished: threading.Event) -> None:
    """The child's watchdog (a daemon thread): once the server is gone, the trainer's
    main loop saves a checkpoint and returns. What can still hold the process is its
    message queue: at exit, multiprocessing waits for the queue's feeder thread to
    write out what was sent, and with nobody reading (the child holds the pipe's read
    end itself, so the writes never fail) that wait never ends. Such a trainer sat
    stopped for good, holding 340 MB, after a SIGTERM and a SIGKILL one second later.
    So: never wait for that flush, and if the process is still there once the main
    loop has finished (or after ORPHAN_GRACE_S, whatever it is doing), end it."""
    while os.getppid() == parent:
        time.sleep(PARENT_POLL_S)
    messages.cancel_join_thread()  # for an exit still to come
    finished.wait(ORPHAN_GRACE_S)
    os._exit(0 if finished.is_set() else 1)


# ----------------------------------------------------------------------------- child side

def _child(spec: dict, commands, messages) -> None:
    # The server that started us, from the spec: if it died before this line ran, our
    # parent is already someone else, and os.getppid() would not tell.
    parent = int(spec.get("parent_pid") or os.getppid())
    finished = threading.Event()
    threading.Thread(target=_watch_parent, args=(parent, messages, finished), name="watch-server",
                     daemon=True).start()
    try:
        _train_until_stopped(spec, commands, messages, parent)
    finally:
        finished.set()


def _train_until_stopped(spec: dict, commands, messages, parent: int) -> None:
    import sys

    # A session of its own. The terminal's Ctrl+C then reaches only the server, which
    # stops us cleanly (a checkpoint, not a KeyboardInterrupt mid-write). And where the
    # kernel shares CPU time between sessions (autogroup, on by default in desktop Linux)
    # the trainer gets a share of its own instead of half of the terminal's: with a
    # software-rendered browser on the same two cores that lifted training from 70% to
    # about 80% of headless (`ism-lab bench dashboard`).
    if hasattr(os, "setsid"):
        os.setsid()

    import torch

    from ism_lab.config import ExperimentConfig
    from ism_lab.dashboard.training_session import TrainingSession
    from ism_lab.errors import UserError
    from ism_lab.rl.trainer import set_threads

    def send(kind: TrainerMessage, **payload) -> None:
        messages.put((trainer_message(kind).value, payload))

    try:
        cfg = ExperimentConfig.model_validate(spec["experiment"])
        set_threads(spec.get("threads") or cfg.ppo.torch_threads)
        session = TrainingSession(cfg, Path(spec["runs_root"]), resume=spec.get("resume"))
    except Exception as exc:  # noqa: BLE001 - reported to the GUI, the process ends
        send(TrainerMessage.ERROR, text=f"{type(exc).__name__}: {exc}", trace=traceback.format_exc())
        return

    running = bool(spec.get("running", True))
    last_weights = last_status = 0.0
    weights_every = float(spec.get("weights_every_s", 2.0))

    def status() -> None:
        c = session.counters
        send(TrainerMessage.STATUS, steps=c.steps, wall_time=c.wall_time, episodes_total=session.episodes_total,
             steps_per_s=c.steps / c.wall_time if c.wall_time > 0 else None, running=running and not session.completed,
             completed=session.completed, run=session.run.name, run_path=str(session.run.path),
             team_size=session.cfg.world.n_robots, layout=session.cfg.layout, threads=torch.get_num_threads(),
             # what the training worlds run with (not just the config): tests and the GUI read it
             comm=session.env.comm.model_dump(mode="json"), occlusion=session.env.world_cfg.sensing.occlusion,
             hub=session.env.hub is not None)

    def checkpoints(saved: Path | None = None) -> None:
        items = [str(p) for p in session.checkpoints()]
        send(TrainerMessage.CHECKPOINTS, items=items, saved=str(saved) if saved else None)

    def history() -> None:
        send(TrainerMessage.HISTORY, rows=session.run.read_metrics())

    def weights() -> None:
        send(TrainerMessage.WEIGHTS, **session.weights())

    send(TrainerMessage.READY, run=session.run.name, run_path=str(session.run.path))
    weights()
    status()
    checkpoints()

    def handle(kind: str, args: dict) -> bool:
        """Apply one command; False means stop the process."""
        nonlocal running
        client = args.pop("client", None)
        try:
            if kind == TrainerCommand.STOP:
                return False
            if kind == TrainerCommand.PAUSE:
                running = False
            elif kind == TrainerCommand.RESUME:
                if not running:
                    session.resume_clock()
                running = True
            elif kind == TrainerCommand.CONFIGURE:
                session.configure(**args)
            elif kind == TrainerCommand.EVENT:
                session.record_event(args)
            elif kind == TrainerCommand.THREADS:
                torch.set_num_threads(max(1, int(args["n"])))
            elif kind == TrainerCommand.NEW_RUN:
                session.new_run(int(args.get("seed", 0)))
                history()
                weights()
                send(TrainerMessage.NOTICE, client=client, text=f"New run {session.run.name}")
            elif kind == TrainerCommand.SAVE:
                path = session.save_checkpoint()
                session.write_summary("running")
                checkpoints(path)
                send(TrainerMessage.NOTICE, client=client, text=f"Saved {path.parent.parent.name}/{path.name}")
            elif kind == TrainerCommand.LOAD:
                run = session.load_checkpoint(args["path"])
                history()
                weights()
                checkpoints()
                send(TrainerMessage.NOTICE, client=client, text=f"Loaded {Path(args['path']).name}: run {run.name} "
                                                                  f"continues at {session.counters.steps} steps")
            elif kind == TrainerCommand.PROBE:
                send(TrainerMessage.PROBE, client=client, modules=sorted(m for m in ("viser", "pymunk", "torch")
                                                                          if m in sys.modules))
            status()
        except UserError as exc:
            send(TrainerMessage.NOTICE, client=client, text=str(exc), error=True)
        return True

    try:
        alive = True
        while alive:
            idle = not running or session.completed
            try:
                # Block while there is nothing to train; otherwise just look.
                item = commands.get(timeout=0.25) if idle else commands.get_nowait()
            except queue.Empty:
                item = None
            while item is not None and alive:
                alive = handle(*item)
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
                messages.cancel_join_thread()
                session.close("stopped")
                return
            now = time.monotonic()
            if running and not session.completed:
                row = session.update()
                if row is not None:
                    send(TrainerMessage.METRICS, row=row)
                if session.completed:
                    send(TrainerMessage.NOTICE, client=None,
                         text=f"{session.cfg.mode}: reached {session.counters.steps} "
                              "steps; training finished (start a new run to go on)")
                    checkpoints()
                now = time.monotonic()
                if now - last_weights >= weights_every:
                    weights()
                    last_weights = now
            if now - last_status >= STATUS_EVERY_S:
                status()
                last_status = now
        session.close("stopped")
        status()
    except Exception as exc:  # noqa: BLE001
        send(TrainerMessage.ERROR, text=f"{type(exc).__name__}: {exc}", trace=traceback.format_exc())


# ----------------------------------------------------------------------------- parent side

class TrainerProcess:
    """Parent-side handle of one mode's trainer process."""

    def __init__(self, mode: str, spec: dict) -> None:
        # spawn, not fork: the parent runs viser's threads and torch, neither fork-safe
        ctx = mp.get_context("spawn")
        self.mode = mode
        spec = {**spec, "parent_pid": os.getpid()}
        self.commands = ctx.Queue()
        self.messages = ctx.Queue()
        self.process = ctx.Process(target=_child, args=(spec, self.commands, self.messages),
                                   name=f"ism-lab-trainer-{mode}", daemon=True)
        self.process.start()

    def send(self, command: TrainerCommand, **args) -> None:
        self.commands.put((trainer_command(command).value, args))

    def poll(self, limit: int = 1000) -> list[tuple[TrainerMessage, dict]]:
        out = []
        for _ in range(limit):
            try:
                kind, payload = self.messages.get_nowait()
            except queue.Empty:
                break
            out.append((trainer_message(kind), payload))
        return out

    @property
    def alive(self) -> bool:
        return self.process.is_alive()

    def stop(self, timeout: float = 30.0) -> list[tuple[TrainerMessage, dict]]:
        """Ask the trainer to finish (it saves a checkpoint), then make sure it is gone.
        Returns the messages it sent meanwhile.

        The queue is drained while waiting: a child cannot exit while its queue's
        feeder thread still holds data for a full pipe, so not reading would turn a
        clean stop into a kill (and a kill mid-message leaves a torn one behind,
        which is why nothing is read after a terminate)."""
        out: list[tuple[TrainerMessage, dict]] = []
        if self.process.is_alive():
            self.send(TrainerCommand.STOP)
            end = time.monotonic() + timeout
            while self.process.is_alive() and time.monotonic() < end:
                out += self.poll()
                self.process.join(0.05)
            if not self.process.is_alive():
                out += self.poll(100_000)
        if self.process.is_alive():
            self.process.terminate()
            self.process.join(5)
        for q in (self.commands, self.messages):
            q.cancel_join_thread()  # never block our own exit on a dead reader
            q.close()
        return out
