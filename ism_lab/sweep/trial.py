"""What one task of a sweep does, wherever it runs (a Ray worker on this machine or on
another node): train a (layout, mode, seed) with the trainer, then evaluate the policy
with several team sizes; or evaluate the scripted baselines.

A task gets everything as values (the resolved config, the run folder's files as bytes
to resume from) and gives everything back as values: it yields event dicts, and the
files it writes go back as bytes, so the driver can mirror them into its output folder
without any shared filesystem. Its own run folder is a temporary directory.

Events: {"event": "started", host, node, pid} | {"event": "progress", phase, steps/done, ...} |
{"event": "files", files} (a new checkpoint: the whole folder, newest checkpoint only) |
{"event": "finished", files, train_s, eval_s}.
"""

from __future__ import annotations

import json
import os
import queue
import socket
import tempfile
import threading
import time
from pathlib import Path, PurePosixPath
from typing import Generator, Iterator

from ism_lab.errors import UserError
from ism_lab.files import atomic_write_bytes, atomic_write_text
from ism_lab.rl.runs import RunDir

EVAL_FILE = "eval.json"
PROGRESS_EVERY_S = 5.0  # a running trial reports its step count at most this often


# ----------------------------------------------------------------------------- files as bytes


def read_json(path: Path) -> dict:
    """A JSON file the sweep wrote, or {} when it is missing or torn."""
    try:
        return json.loads(Path(path).read_text())
    except (OSError, json.JSONDecodeError):
        return {}


def checkpoint_at(folder: Path, steps: int) -> Path | None:
    """The checkpoint a run wrote at `steps` agent steps: the first at or after it (the
    trainer checkpoints at the first update that reaches each interval)."""
    found = [(int(p.stem.split("_")[-1]), p) for p in Path(folder).glob("checkpoints/ckpt_*.pt")]
    later = sorted((n, p) for n, p in found if n >= steps)
    return later[0][1] if later else None


def pack_folder(folder: Path, checkpoints: bool = True, at_steps=()) -> dict[str, bytes]:
    """Every file of a run folder as {relative posix path: bytes}; of the checkpoints only
    the newest (the one a resume starts from), or none, and those an evaluation asks for
    (`at_steps`, see `checkpoint_at`)."""
    folder = Path(folder)
    out: dict[str, bytes] = {}
    if not folder.is_dir():
        return out
    ckpts = sorted(folder.glob("checkpoints/ckpt_*.pt"))
    keep = {ckpts[-1]} if (checkpoints and ckpts) else set()
    keep |= {p for p in (checkpoint_at(folder, n) for n in at_steps) if p is not None}
    for path in sorted(folder.rglob("*")):
        if not path.is_file() or path.name.startswith("."):
            continue  # atomic writes' temp files
        if path.parent.name == "checkpoints" and path not in keep:
            continue
        out[path.relative_to(folder).as_posix()] = path.read_bytes()
    return out


def safe_relpath(rel: str) -> PurePosixPath:
    """Refuse a path that would land outside the folder (the bytes may come from a node
    the driver does not control)."""
    p = PurePosixPath(rel)
    if p.is_absolute() or not p.parts or any(part in ("..", "") for part in p.parts):
        raise UserError(f"refusing a file path from a task that leaves its run folder: {rel!r}")
    return p


def write_files(folder: Path, files: dict[str, bytes]) -> None:
    """Write shipped files into `folder` atomically; when they hold a checkpoint, the
    checkpoints there that were not shipped go (the folder keeps the one a resume needs,
    and those an evaluation asks for: `pack_folder`'s `at_steps`)."""
    folder = Path(folder)
    for rel, data in files.items():
        atomic_write_bytes(folder / safe_relpath(rel), data)
    shipped = {folder / rel for rel in files if rel.startswith("checkpoints/")}
    if shipped:
        for old in (folder / "checkpoints").glob("ckpt_*.pt"):
            if old not in shipped:
                old.unlink(missing_ok=True)


# ----------------------------------------------------------------------------- the trainer, streaming


class StreamingRunDir(RunDir):
    """A RunDir that also reports what the trainer writes: its step count as it goes and
    the whole folder at every checkpoint (the trainer's own hooks, no change to it), with
    the checkpoints the evaluation will ask for (`keep_at`: agent steps), which the
    sweep's copy would otherwise drop for the newest."""

    def __init__(self, name: str, root: Path, notify, keep_at=()):
        super().__init__(name, root)
        self._notify = notify
        self._keep_at = tuple(keep_at)
        self._last_progress = 0.0
        self.stop = threading.Event()  # set: the trainer stops at its next metrics row

    def append_metrics(self, row: dict) -> None:
        if self.stop.is_set():  # the trainer's Ctrl+C path: a checkpoint, then it ends
            raise KeyboardInterrupt
        super().append_metrics(row)
        now = time.monotonic()
        if now - self._last_progress >= PROGRESS_EVERY_S:
            self._last_progress = now
            self._notify(
                {"event": "progress", "phase": "train", "steps": int(row["steps"]), "avg_reward": row.get("avg_reward")}
            )

    def save_checkpoint(self, state: dict, keep: int) -> Path:
        path = super().save_checkpoint(state, keep)
        files = pack_folder(self.path, at_steps=self._keep_at)
        self._notify({"event": "files", "steps": int(state["steps"]), "files": files})
        return path


_DONE = object()


def _train(task: dict, folder: Path) -> Iterator[dict]:
    """Run the trainer in a thread and pass on what it reports as it reports it (a
    generator cannot yield from inside the trainer's callbacks)."""
    from ism_lab.config import ExperimentConfig, validate_section
    from ism_lab.interventions.schedule import parse_schedule
    from ism_lab.rl.ppo import train

    cfg = validate_section(ExperimentConfig, task["config"], f"trial {task['name']}")
    events: queue.Queue = queue.Queue()
    run = StreamingRunDir(folder.name, folder.parent, events.put, task["eval"].get("checkpoints", ()))
    resume = task["train"] == "resume"
    schedule = parse_schedule(task["schedule"], f"the schedule of {task['name']}") if task.get("schedule") else None
    if not resume:
        run.create(task["config"])
        if schedule is not None:
            run.keep_schedule(schedule)  # the trial keeps what it ran (a rerun and `--reuse` compare it)
    outcome: dict = {}

    def body():
        try:
            outcome["summary"] = train(
                cfg,
                run,
                resume=resume,
                progress=False,
                config_to_write=task["config"] if resume else None,
                schedule=schedule,
            )
        except BaseException as exc:  # handed to the generator, which raises it
            outcome["error"] = exc
        finally:
            events.put(_DONE)

    thread = threading.Thread(target=body, name=f"train-{task['name']}", daemon=True)
    thread.start()
    try:
        while (event := events.get()) is not _DONE:
            yield event
    finally:
        # interrupted (Ctrl+C in a sweep run in this process) or closed early: stop the
        # trainer before its folder goes, so nothing writes into a folder being removed
        run.stop.set()
        thread.join()
    if "error" in outcome:
        raise outcome["error"]
    if outcome["summary"]["status"] != "completed":
        raise RuntimeError(f"training of {task['name']} ended with status {outcome['summary']['status']!r}")


# ----------------------------------------------------------------------------- evaluation


def _evaluate(task: dict, folder: Path) -> Iterator[dict]:
    from ism_lab.sweep.conditions import expand, run_conditions
    from ism_lab.config import ExperimentConfig, validate_section
    from ism_lab.rl.evaluate import evaluate_policies, load_run

    spec = task["eval"]
    if task["kind"] == "trial":
        cfg, net, record = load_run(folder.name, root=folder.parent)
        policy_steps = int(record["steps"])
        total = len(spec["robots"]) * (2 if spec["sampled"] else 1)
    else:
        cfg = validate_section(ExperimentConfig, task["config"], f"baselines {task['name']}")
        net, policy_steps = None, None
        total = len(spec["robots"]) * len(spec["baselines"])
    total += len(expand(spec.get("conditions")))
    total += len(spec.get("checkpoints", ())) * len(spec["robots"]) * (2 if spec["sampled"] else 1)
    t0 = time.perf_counter()

    def table2_rows(policy, baselines):  # Table II's evaluation of a policy (and the baselines)
        return evaluate_policies(
            cfg,
            policy,
            robots=spec["robots"],
            steps=spec["steps"],
            layout=cfg.layout,
            mode=cfg.mode,
            seed=spec["seed"],
            n_envs=spec["n_envs"],
            baselines=baselines,
            sampled=spec["sampled"],
        )

    rows = []
    for row in table2_rows(net, spec["baselines"]):
        rows.append(row)
        yield {"event": "progress", "phase": "eval", "done": len(rows), "total": total}
    if spec.get("conditions"):
        conditions = []
        for row in run_conditions(cfg, net, spec, deterministic=spec["condition_actions"] == "deterministic"):
            conditions.append(row)
            yield {"event": "progress", "phase": "eval", "done": len(rows) + len(conditions), "total": total}
    at: list[dict] = []
    for wanted in spec.get("checkpoints", ()):  # the same evaluation of a checkpoint of the run
        net_then, steps_then = _checkpoint_policy(folder, wanted, task["name"], cfg.mode)
        rows_then = []
        for row in table2_rows(net_then, []):
            rows_then.append(row)
            done = len(rows) + (len(conditions) if spec.get("conditions") else 0) + sum(len(a["rows"]) for a in at)
            yield {"event": "progress", "phase": "eval", "done": done + len(rows_then), "total": total}
        at.append({"wanted": wanted, "policy_steps": steps_then, "rows": rows_then})
    record = {
        "spec": spec,
        "policy_steps": policy_steps,
        "episode_length": cfg.world.episode_length,
        "wall_s": round(time.perf_counter() - t0, 3),
        "rows": rows,
    }
    if spec.get("conditions"):
        record["conditions"] = conditions
    if at:
        record["checkpoints"] = at
    folder.mkdir(parents=True, exist_ok=True)
    atomic_write_text(folder / EVAL_FILE, json.dumps(record, indent=1) + "\n")


def _checkpoint_policy(folder: Path, wanted: int, name: str, mode: str):
    """(network, agent steps) of the run's checkpoint at `wanted` steps."""
    from ism_lab.errors import UserError
    from ism_lab.rl.evaluate import network_of
    from ism_lab.rl.runs import load_torch_file

    path = checkpoint_at(folder, wanted)
    if path is None:
        raise UserError(
            f"{name}: no checkpoint at or after {wanted:,} agent steps in {folder / 'checkpoints'} "
            "(eval.checkpoints: was it deleted, or written by a run with another checkpoint interval?)"
        )
    state = load_torch_file(path, "checkpoint")
    return network_of(state, mode, path), int(state["steps"])


# ----------------------------------------------------------------------------- the task


def _ray_node_id() -> str | None:
    """The Ray node this task runs on (two nodes may share a host name), or None
    outside Ray."""
    try:
        import ray

        return ray.get_runtime_context().get_node_id() if ray.is_initialized() else None
    except Exception:  # noqa: BLE001 - only a label for task.json
        return None


def run_task(task: dict) -> Generator[dict, None, None]:
    """The body of one sweep task; `task` is a plain dict built by `ism_lab.sweep.plan.payload`:
    kind ("trial" | "baseline"), name, config (an ExperimentConfig as a dict), train
    (None | "fresh" | "resume"), eval (the evaluation spec), files (the run folder's
    files to start from), threads (torch CPU threads: what the task declared to Ray)."""
    import torch

    torch.set_num_threads(int(task["threads"]))
    yield {"event": "started", "host": socket.gethostname(), "node": _ray_node_id(), "pid": os.getpid()}
    times = {"train_s": 0.0, "eval_s": 0.0}
    with tempfile.TemporaryDirectory(prefix="ism-lab-task-") as tmp:
        folder = Path(tmp) / task["name"]
        folder.mkdir()
        write_files(folder, task["files"])
        if task.get("train"):
            t0 = time.perf_counter()
            yield from _train(task, folder)
            times["train_s"] = round(time.perf_counter() - t0, 3)
        t0 = time.perf_counter()
        yield from _evaluate(task, folder)
        times["eval_s"] = round(time.perf_counter() - t0, 3)
        # an evaluation-only task did not get (and need not send back) the checkpoint
        keep_at = task["eval"].get("checkpoints", ()) if task.get("train") else ()  # an eval: ours has them
        files = pack_folder(folder, checkpoints=bool(task.get("train")), at_steps=keep_at)
    yield {"event": "finished", "files": files, **times}
