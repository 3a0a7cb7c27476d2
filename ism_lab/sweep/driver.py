"""Running a planned sweep on Ray (a local one, or a cluster; with one CPU, in this
process) and mirroring what its tasks send back into the output folder on this machine:

    OUT/sweep.json                     what was asked for, and every invocation (when, where)
    OUT/runs/<layout>_<mode>_seed<s>/  a run folder (ism_lab.rl.runs) + eval.json + task.json
    OUT/baselines/<layout>_seed<s>/    eval.json of the random and greedy policies

The output folder is the only state: a rerun plans from it (`ism_lab.sweep.plan`).
Tasks stream their checkpoints back as they are written, so an interrupted sweep loses
at most one checkpoint interval of each running trial, on whatever node it ran.
"""

from __future__ import annotations

import contextlib
import fcntl
import json
import os
import re
import signal
import socket
import sys
import time
import traceback
from typing import IO, cast
from dataclasses import dataclass, field
from pathlib import Path

from ism_lab.errors import UserError
from ism_lab.files import atomic_write_text
from ism_lab.rl.loggers import shared_stores
from ism_lab.rl.runs import RunDir
from ism_lab.sweep.config import Sweep, threads_per_task
from ism_lab.sweep.plan import Task, payload, plan, reuse_trials, tasks_of
from ism_lab.sweep.progress import Progress
from ism_lab.sweep.trial import read_json, run_task, write_files

SWEEP_FILE = "sweep.json"
TASK_FILE = "task.json"
HEARTBEAT_S = 60.0  # a status line at least this often while tasks run


# ----------------------------------------------------------------------------- the output folder


class OutputLock:
    """One sweep per output folder at a time: two would write the same run folders."""

    def __init__(self, out: Path):
        self.path = Path(out) / ".reproduce.lock"
        self.fd: IO[str] | None = None

    def __enter__(self):
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self.fd = fd = open(self.path, "w")
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            fd.close()
            raise UserError(
                f"another `ism-lab reproduce` is running on {self.path.parent}; wait for it or choose another --out"
            ) from None
        return self

    def __exit__(self, *exc):
        if self.fd is not None:
            fcntl.flock(self.fd, fcntl.LOCK_UN)
            self.fd.close()


def record_invocation(out: Path, sweep: Sweep, info: dict) -> int:
    """Write sweep.json (the sweep as asked for now) and append this invocation; returns
    its index, for `update_invocation`."""
    path = Path(out) / SWEEP_FILE
    old = read_json(path)
    invocations = old.get("invocations", [])
    invocations.append(info)
    atomic_write_text(path, json.dumps({**sweep.describe(out), "invocations": invocations}, indent=1) + "\n")
    return len(invocations) - 1


def update_invocation(out: Path, index: int, **info) -> None:
    """Add to this invocation's record: its `alive_s` at each heartbeat while tasks run,
    its `wall_s` and outcome when it ends."""
    path = Path(out) / SWEEP_FILE
    data = read_json(path)
    data["invocations"][index].update(info)
    atomic_write_text(path, json.dumps(data, indent=1) + "\n")


# ----------------------------------------------------------------------------- the driver


@dataclass
class SweepResult:
    planned: dict[str, int]
    failed: list[str] = field(default_factory=list)
    cluster: dict | None = None
    wall_s: float = 0.0


def _echo(msg: str) -> None:
    print(f"[{time.strftime('%H:%M:%S')}] {msg}", flush=True)


def _finished_line(task: Task) -> str:
    if task.kind == "baseline":
        return f"finished baselines {task.name}"
    rewards = [
        r["avg_reward"]
        for r in RunDir(task.folder.name, task.folder.parent).read_metrics()
        if r["avg_reward"] == r["avg_reward"]
    ]
    shown = f"max avg reward {max(rewards):.1f}, last {rewards[-1]:.1f}" if rewards else "no episode ended"
    return f"finished {task.name}: {shown}"


def run_sweep(
    sweep: Sweep,
    out: Path,
    *,
    address: str | None = None,
    cpus: int | None = None,
    echo=_echo,
    heartbeat_s: float = HEARTBEAT_S,
    reuse: Path | None = None,
) -> SweepResult:
    """Plan from the output folder, run what is left on Ray (in this process when only one
    CPU is asked for: `cpus=1`, or a machine of one core), mirror results into it.
    `reuse`: another sweep's output folder to take finished trials from (`reuse_trials`)."""
    from ism_lab.sweep.cluster import connect, describe_machine, shutdown

    out = Path(out)
    t_start = time.time()
    with OutputLock(out):
        if reuse is not None:
            copied = reuse_trials(tasks_of(sweep, out), Path(reuse))
            echo(f"took {len(copied)} trained trial(s) from {reuse}; they are only evaluated here")
        tasks = plan(sweep, out)
        counts = {a: sum(t.action == a for t in tasks) for a in ("skip", "fresh", "resume", "eval")}
        result = SweepResult(planned=counts)
        todo = [t for t in tasks if t.action != "skip"]
        echo(
            f"{len(tasks)} tasks into {out}: {counts['skip']} finished before, {counts['fresh']} to start, "
            f"{counts['resume']} to resume from a checkpoint, {counts['eval']} to evaluate only"
        )
        index = record_invocation(
            out,
            sweep,
            {
                "started": time.strftime("%Y-%m-%d %H:%M:%S %z"),
                # the command as typed, not where its script lives
                "argv": ["ism-lab", *sys.argv[1:]],
                "machine": describe_machine(),
                "planned": counts,
            },
        )
        if not todo:
            update_invocation(out, index, wall_s=round(time.time() - t_start, 1), failed=[])
            return result

        threads = threads_per_task(sweep)
        alive = _Alive(out, index, t_start, heartbeat_s)
        previous_term = _term_as_interrupt()
        stores = shared_stores(out / "runs")  # the trials' W&B and MLflow files: this folder's (rl/loggers.py)
        stores.__enter__()
        try:
            if address is None and (cpus or os.cpu_count() or 1) == 1:
                # one task at a time: Ray would only add its start-up (10-30 s) and a
                # worker process per task; the tasks and the files they send are the same
                result.cluster = {
                    "where": "this process (one CPU, so no Ray)",
                    "address": None,
                    "cpus": 1,
                    "nodes": 1,
                    "hosts": [socket.gethostname()],
                    "node_ids": [],
                }
                echo(f"{result.cluster['where']}: one task at a time")
                _run_here(todo, _progress(tasks, slots=1), result, echo, alive, threads)
            else:
                import ray

                result.cluster = connect(address, cpus, out)
                # ray.init puts in a SIGTERM handler of its own, which logs a stack and
                # aborts the driver: ours again, or a SIGTERM leaves no record of the run
                _term_as_interrupt()
                slots = max(1, result.cluster["cpus"] // threads)
                echo(
                    f"{result.cluster['where']}: {result.cluster['cpus']} CPUs on {result.cluster['nodes']} "
                    f"node(s), {threads} CPU(s) per task: {slots} at a time"
                )
                # max_retries=0: a retry would restart from the files the task was first given,
                # not from its newest checkpoint; a rerun of the sweep does that instead
                remote = ray.remote(num_cpus=threads, max_retries=0)(run_task)
                streams = {remote.options(name=f"ism-lab {t.name}").remote(payload(t, threads)): t for t in todo}
                _drive(streams, _progress(tasks, slots), result, echo, alive)
        except KeyboardInterrupt:
            echo(
                "interrupted: finished tasks and the last checkpoint of each running one are kept in "
                f"{out}; run the same command again to resume"
            )
            update_invocation(out, index, wall_s=round(time.time() - t_start, 1), interrupted=True)
            raise
        finally:
            shutdown()
            stores.__exit__(None, None, None)
            if previous_term is not _NOT_INSTALLED:
                signal.signal(signal.SIGTERM, previous_term or signal.SIG_DFL)
        result.wall_s = time.time() - t_start
        update_invocation(out, index, wall_s=round(result.wall_s, 1), failed=result.failed, cluster=result.cluster)
    return result


def _progress(tasks: list[Task], slots: int) -> Progress:
    progress = Progress(slots=slots)
    for t in tasks:
        progress.add(t.name, t.kind, t.steps_total, t.steps_done, skipped=t.action == "skip")
    return progress


def _failed(task: Task, exc: Exception, progress: Progress, result: SweepResult, echo) -> None:
    _record_failure(task, exc)
    result.failed.append(task.name)
    progress.update(task.name, {"event": "failed"})
    echo(f"failed {task.name}: {_short(task, exc)} (details in {task.folder / 'error.txt'})")


def _run_here(todo: list[Task], progress: Progress, result: SweepResult, echo, alive: "_Alive", threads: int) -> None:
    """The tasks one after another in this process, each event mirrored as `_drive`
    mirrors a Ray task's (a task that raises is recorded and the next one starts)."""
    last_line = 0.0
    for task in todo:
        try:
            # closing: on Ctrl+C the task's generator is closed here, which stops its
            # trainer and removes its temporary folder before the interrupt goes on
            with contextlib.closing(run_task(payload(task, threads))) as events:
                for event in events:
                    if _apply(task, event, progress, echo) or time.monotonic() - last_line >= alive.every_s:
                        echo(progress.line())
                        last_line = time.monotonic()
                    alive.beat()
        except Exception as exc:  # noqa: BLE001 - the task failed; the sweep goes on, as on Ray
            _failed(task, exc, progress, result, echo)
            echo(progress.line())


def _drive(streams: dict, progress: Progress, result: SweepResult, echo, alive: "_Alive") -> None:
    """Take every task's events as they come, mirror them, print the status line when
    it changes (and every heartbeat), until every task has ended."""
    import ray

    last_line = 0.0
    while streams:
        ready, _ = ray.wait(list(streams), num_returns=1, timeout=1.0)
        changed = False
        for stream in ready:
            task = streams[stream]
            try:
                # an ObjectRefGenerator, which Ray's annotations give as a plain ref
                event = cast(dict, ray.get(next(stream)))  # type: ignore[arg-type]
            except StopIteration:
                del streams[stream]
                continue
            except Exception as exc:  # the task raised, or its worker died
                del streams[stream]
                _failed(task, exc, progress, result, echo)
                changed = True
                continue
            changed |= _apply(task, event, progress, echo)
        if changed or time.monotonic() - last_line >= alive.every_s:
            echo(progress.line())
            last_line = time.monotonic()
        alive.beat()


class _Alive:
    """Records in sweep.json, every heartbeat, how long this invocation has run: one
    killed outright (SIGKILL, a machine gone) then still counts in the report's wall time,
    up to its last heartbeat, where it would otherwise leave no trace of its time."""

    def __init__(self, out: Path, index: int, t_start: float, every_s: float):
        self.out, self.index, self.t_start, self.every_s = out, index, t_start, every_s
        self.last = time.monotonic()

    def beat(self) -> None:
        if time.monotonic() - self.last >= self.every_s:
            update_invocation(self.out, self.index, alive_s=round(time.time() - self.t_start, 1))
            self.last = time.monotonic()


_NOT_INSTALLED = object()


def _term_as_interrupt():
    """A SIGTERM (a closed session, `kill`) stops the sweep like Ctrl+C: the local Ray is
    shut down and the invocation recorded, instead of orphaning Ray's processes."""

    def handler(signum, frame):
        raise KeyboardInterrupt

    try:
        return signal.signal(signal.SIGTERM, handler)
    except ValueError:  # not the main thread: leave signals alone
        return _NOT_INSTALLED


def _apply(task: Task, event: dict, progress: Progress, echo) -> bool:
    """Mirror a task's event into the output folder; True when the status line changed."""
    kind = event.get("event")
    if kind == "started":
        task.host, task.node = event.get("host", ""), event.get("node")
        echo(f"started {task.name} ({task.action}) on {task.host}")
    if kind in ("files", "finished"):
        write_files(task.folder, event["files"])
    changed = progress.update(task.name, event)
    if kind == "finished":
        info = {
            "host": task.host,
            "node": task.node,
            "action": task.action,
            "train_s": event.get("train_s"),
            "eval_s": event.get("eval_s"),
            "finished": time.strftime("%Y-%m-%d %H:%M:%S %z"),
        }
        atomic_write_text(task.folder / TASK_FILE, json.dumps(info, indent=1) + "\n")
        (task.folder / "error.txt").unlink(missing_ok=True)
        echo(_finished_line(task))
    return changed


def _local_paths(task: Task, text: str) -> str:
    """A task names files in its own temporary copy of the run folder; name ours."""
    return re.sub(r"\S*/ism-lab-task-[^/\s]+/" + re.escape(task.name), str(task.folder), text)


def _short(task: Task, exc: Exception) -> str:
    cause = getattr(exc, "cause", None) or exc
    text = str(cause).strip().splitlines()
    return _local_paths(task, f"{type(cause).__name__}: {text[-1] if text else ''}")[:400]


def _record_failure(task: Task, exc: Exception) -> None:
    task.folder.mkdir(parents=True, exist_ok=True)
    text = "".join(traceback.format_exception(type(exc), exc, exc.__traceback__))
    atomic_write_text(task.folder / "error.txt", _local_paths(task, text))
