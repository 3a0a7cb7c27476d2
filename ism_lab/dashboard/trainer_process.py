"""A mode's trainer in its own process, so training and the GUI never share a Python
interpreter (no GIL contention, and a trainer crash cannot take the server down).

    dashboard --commands--> trainer      pause, resume, configure, new_run, save, load,
                                         event, threads, probe, stop
    dashboard <--messages-- trainer      ready, status, metrics, weights, history,
                                         checkpoints, notice, probe, error

Both directions are multiprocessing queues of (kind, dict) tuples; everything in them
is plain Python and numpy. The kinds are the names in `trainer_messages.py`, which
both sides check before putting one on a queue. The child's side is `trainer_child.py`
(a table from each command to what it does); it imports neither viser nor the GUI modules.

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

from ism_lab.dashboard.trainer_messages import TrainerCommand, TrainerMessage, trainer_command, trainer_message

PARENT_POLL_S = 0.2  # how often the watchdog looks for the server
ORPHAN_GRACE_S = 60.0  # time an orphaned trainer gets to save its checkpoint and go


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
    threading.Thread(target=_watch_parent, args=(parent, messages, finished), name="watch-server", daemon=True).start()
    try:
        _train_until_stopped(spec, commands, messages, parent)
    finally:
        finished.set()


def _train_until_stopped(spec: dict, commands, messages, parent: int) -> None:
    # A session of its own. The terminal's Ctrl+C then reaches only the server, which
    # stops us cleanly (a checkpoint, not a KeyboardInterrupt mid-write). And where the
    # kernel shares CPU time between sessions (autogroup, on by default in desktop Linux)
    # the trainer gets a share of its own instead of half of the terminal's: with a
    # software-rendered browser on the same two cores that lifted training from 70% to
    # about 80% of headless (`ism-lab bench dashboard`).
    if hasattr(os, "setsid"):
        os.setsid()

    from ism_lab.dashboard.trainer_child import TrainerChild

    child = TrainerChild.start(spec, messages)
    if child is not None:
        give_way(int(spec.get("nice", 0)))  # once started: a start at full speed is soon over
        child.run(commands, parent)


def give_way(nice: int) -> None:
    """The dashboard's trainer_nice. Where the kernel shares CPU time between sessions
    (autogroup), a session's processes are weighed together, so a plain nice would only
    rank this process against itself: the session's own nice value is what ranks it
    against the server and the browser. Where it does not, the plain nice does."""
    if nice <= 0:
        return
    try:
        with open("/proc/self/autogroup", "w") as f:
            f.write(str(nice))
    except OSError:
        pass  # no autogroup here (another OS, or a kernel without it)
    os.nice(nice)


# ----------------------------------------------------------------------------- parent side


SETTING_FIELDS = frozenset({"team_size", "layout", "comm", "occlusion"})
# The fields of a trainer's setting each command may set (the dashboard's state set them
# already when it sent it): a CONFIGURE those it names; an intervention (a robot placed or
# removed, one taken offline), a new run and a loaded checkpoint any of them.
SETS_FIELDS = {
    TrainerCommand.CONFIGURE: lambda args: SETTING_FIELDS & frozenset(args),
    TrainerCommand.CHANGE: lambda args: SETTING_FIELDS,
    TrainerCommand.NEW_RUN: lambda args: SETTING_FIELDS,
    TrainerCommand.LOAD: lambda args: SETTING_FIELDS,
}


class InFlight:
    """The commands sent to one trainer, counted, and the fields of its setting each one
    among them may set (team_size, layout, comm, occlusion: `SETS_FIELDS`).

    The trainer counts the commands it has taken (`TrainerChild.handled`) and says how
    many with each change and status it reports. A field set by a command it had not
    taken then was set by the dashboard after what the trainer reports, and the trainer
    takes that value next: the dashboard's state keeps it rather than adopt the
    trainer's from before."""

    def __init__(self) -> None:
        self.sent = 0
        self._configures: list[tuple[int, frozenset[str]]] = []  # (its number, the fields it may set)

    def sent_one(self, command: TrainerCommand, args: dict) -> None:
        self.sent += 1
        sets = SETS_FIELDS.get(command)
        if sets is not None:
            self._configures.append((self.sent, sets(args)))

    def fields_after(self, handled: int) -> set[str]:
        """The fields set by the commands the trainer had not taken when it had taken
        `handled` commands (those it had are forgotten)."""
        self._configures = [(n, f) for n, f in self._configures if n > handled]
        return set().union(*(f for _, f in self._configures))


class TrainerProcess:
    """Parent-side handle of one mode's trainer process."""

    def __init__(self, mode: str, spec: dict) -> None:
        # spawn, not fork: the parent runs viser's threads and torch, neither fork-safe
        ctx = mp.get_context("spawn")
        self.mode = mode
        spec = {**spec, "parent_pid": os.getpid()}
        self.commands = ctx.Queue()
        self.messages = ctx.Queue()
        self.process = ctx.Process(
            target=_child, args=(spec, self.commands, self.messages), name=f"ism-lab-trainer-{mode}", daemon=True
        )
        self.process.start()
        self.in_flight = InFlight()

    def send(self, command: TrainerCommand, **args) -> None:
        command = trainer_command(command)
        self.in_flight.sent_one(command, args)
        self.commands.put((command.value, args))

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
