"""The modes' trainers (one process each, for the five methods) and how they share the CPU.

Default: only the mode on screen trains; the others' processes wait (blocked on their
command queue, using no CPU) with network, optimiser and step count kept in memory, so
switching back continues where that mode stopped. "Train all modes" lets them all
run at once, each with a share of the cores (torch threads = cores / running).
A mode's process starts the first time it is needed.
"""

from __future__ import annotations

import os
import threading
from dataclasses import dataclass, field

from ism_lab.dashboard.trainer_messages import TrainerCommand, TrainerMessage, trainer_command
from ism_lab.dashboard.trainer_process import TrainerProcess


@dataclass
class TrainerInfo:
    """What the dashboard last heard from one trainer."""

    status: dict = field(default_factory=dict)
    checkpoints: list[str] = field(default_factory=list)
    run: str | None = None
    run_path: str | None = None
    error: str | None = None
    changes: list[dict] = field(default_factory=list)  # the interventions it made, as events


class TrainerPool:
    def __init__(self, modes: tuple[str, ...], make_spec, threads: int | None) -> None:
        """`make_spec(mode)` -> the child's start spec (experiment dict with the current
        team and layout, runs folder, seed). `threads`: torch threads of a trainer that
        trains alone (the experiment's ppo.torch_threads, as `ism-lab train` uses;
        None: all cores)."""
        self.modes = modes
        self.make_spec = make_spec
        self.procs: dict[str, TrainerProcess] = {}
        self.info = {m: TrainerInfo() for m in modes}
        self.selected: str | None = None
        self.paused = False
        self.train_all = False
        try:
            self.cores = len(os.sched_getaffinity(0))
        except AttributeError:
            self.cores = os.cpu_count() or 1
        self.solo_threads = threads or self.cores

    def ensure(self, mode: str, **extra) -> TrainerProcess:
        """The mode's process, started if it is not running; `extra` goes into a new
        process's spec (`resume`: a checkpoint of a run in the runs folder to go on from)."""
        proc = self.procs.get(mode)
        if proc is None or not proc.alive:
            spec = {**self.make_spec(mode), **extra}
            spec["running"] = self._should_run(mode)
            spec["threads"] = self._threads()
            proc = TrainerProcess(mode, spec)
            self.procs[mode] = proc
            self.info[mode].error = None
        return proc

    def _should_run(self, mode: str) -> bool:
        return not self.paused and (self.train_all or mode == self.selected)

    def _threads(self) -> int:
        """Alone, a trainer gets what `ism-lab train` would use; several at once share
        the cores instead of each spawning threads for all of them."""
        if not self.train_all:
            return self.solo_threads
        return max(1, min(self.solo_threads, self.cores // len(self.modes)))

    def apply(self, selected: str, paused: bool, train_all: bool) -> None:
        """Start, pause and resume processes so the set that trains matches the state."""
        self.selected, self.paused, self.train_all = selected, paused, train_all
        wanted = self.modes if train_all else (selected,)
        for mode in wanted:
            self.ensure(mode)
        threads = self._threads()
        for mode, proc in self.procs.items():
            proc.send(TrainerCommand.THREADS, n=threads)
            proc.send(TrainerCommand.RESUME if self._should_run(mode) else TrainerCommand.PAUSE)

    def restart(self, mode: str, **extra) -> TrainerProcess:
        """A new process for the mode (`extra` as in `ensure`). The old one, if any, is
        told to stop (it saves its checkpoint and closes its run) and is waited for on a
        thread of its own, so the GUI does not stall meanwhile; its last messages are
        dropped, and the new one reports afresh."""
        old = self.procs.pop(mode, None)
        if old is not None:
            threading.Thread(target=old.stop, name=f"stop-trainer-{mode}", daemon=True).start()
        self.info[mode] = TrainerInfo()
        return self.ensure(mode, **extra)

    def broadcast_to(self, mode: str, command: TrainerCommand, **args) -> None:
        """To the mode's trainer if it is started (one not started gets the settings at start)."""
        command = trainer_command(command)
        proc = self.procs.get(mode)
        if proc is not None:
            proc.send(command, **args)

    def send(self, mode: str, command: TrainerCommand, **args) -> None:
        command = trainer_command(command)  # a misspelt one raises before a process is started for it
        self.ensure(mode).send(command, **args)

    def broadcast(self, command: TrainerCommand, **args) -> None:
        """To every started trainer (one not started yet gets the settings at start)."""
        command = trainer_command(command)  # raises even while no trainer is started
        for proc in self.procs.values():
            proc.send(command, **args)

    def record_event(self, modes, **event) -> None:
        """Record a live change in the run folder(s) with each run's current step (a
        trainer not started yet has no run to record it in; it starts with the change)."""
        for mode in modes:
            proc = self.procs.get(mode)
            if proc is not None:
                proc.send(TrainerCommand.EVENT, **event)

    def poll(self) -> list[tuple[str, TrainerMessage, dict]]:
        out = []
        for mode, proc in list(self.procs.items()):
            for kind, payload in proc.poll():
                out.append((mode, kind, payload))
            if not proc.alive and self.info[mode].error is None:
                self.info[mode].error = f"trainer process ended (exit code {proc.process.exitcode})"
                out.append((mode, TrainerMessage.ERROR, {"text": self.info[mode].error}))
        return out

    def stop(self) -> None:
        for proc in self.procs.values():
            if proc.alive:
                proc.send(TrainerCommand.STOP)
        for proc in self.procs.values():
            proc.stop()
        self.procs.clear()
