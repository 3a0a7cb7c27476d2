"""Planning a sweep from its output folder: every (layout x mode x seed) trial and every
(layout x seed) baseline evaluation becomes a Task, and what the folder already holds
decides its action.

A trial with its policy and a matching evaluation is skipped, one with a checkpoint
resumes from it (the trainer's resume), one with a policy but no evaluation is only
evaluated; anything else starts fresh. A folder trained with another config, or for more
steps than asked for, is refused: a report must not mix them.

Baselines: the scripted policies read only the local part of an observation, so their
results do not depend on the mode; they are evaluated once per (layout, seed) on the same
worlds as that seed's trained policies (evaluation seed = eval.seed_offset + seed).
"""

from __future__ import annotations

import shutil
from dataclasses import dataclass
from pathlib import Path

from ism_lab.config import ExperimentConfig, validate_section
from ism_lab.errors import UserError
from ism_lab.interventions.schedule import SCHEDULE_FILE, load_schedule
from ism_lab.methods import METHODS
from ism_lab.rl.runs import RunDir
from ism_lab.sweep.conditions import for_mode
from ism_lab.sweep.config import Sweep, layout_stem
from ism_lab.sweep.trial import EVAL_FILE, pack_folder, read_json


@dataclass
class Task:
    kind: str  # "trial" | "baseline"
    name: str
    layout: str
    mode: str | None  # None for baselines
    seed: int
    folder: Path
    config: ExperimentConfig
    eval_spec: dict
    schedule: str | None = None  # the schedule a trial trains with, as its YAML (None: none)
    action: str = "fresh"  # skip | fresh | resume | eval
    steps_done: int = 0  # training steps the output folder already holds
    host: str = ""  # the machine it ran on
    node: str | None = None  # the Ray node it ran on

    @property
    def steps_total(self) -> int:
        return self.config.ppo.max_steps if self.kind == "trial" else 0


def trial_name(layout: str, mode: str, seed: int) -> str:
    return f"{layout_stem(layout)}_{mode}_seed{seed}"


def baseline_name(layout: str, seed: int) -> str:
    return f"{layout_stem(layout)}_seed{seed}"


def eval_spec(sweep: Sweep, seed: int, trained: bool, mode: str | None = None) -> dict:
    e = sweep.config.eval
    spec = {
        "robots": list(e.robots),
        "steps": e.steps,
        "n_envs": e.n_envs,
        "seed": e.seed_offset + seed,
        "sampled": e.sampled if trained else False,
        "baselines": [] if trained else list(e.baselines),
    }
    if trained and e.checkpoints:  # only then: the specs of sweeps without keep their old form
        spec["checkpoints"] = list(e.checkpoints)
    cond = for_mode(sweep.config.conditions, mode) if trained else []
    if cond:
        spec["conditions"] = cond
        spec["condition_actions"] = sweep.config.report.actions
    return spec


def tasks_of(sweep: Sweep, out: Path) -> list[Task]:
    """Every task of the sweep (not yet planned), trials first: they are the long ones,
    so the baselines fill the cores at the end."""
    out = Path(out)
    c = sweep.config
    tasks = []
    for layout in c.layouts:
        for mode in c.modes:
            for seed in sweep.seeds:
                name = trial_name(layout, mode, seed)
                tasks.append(
                    Task(
                        "trial",
                        name,
                        layout,
                        mode,
                        seed,
                        out / "runs" / name,
                        sweep.trial_config(layout, mode, seed),
                        eval_spec(sweep, seed, True, mode),
                        sweep.schedule.to_yaml() if sweep.schedule else None,
                    )
                )
    if c.eval.baselines:
        for layout in c.layouts:
            for seed in sweep.seeds:
                name = baseline_name(layout, seed)
                # the scripted policies read only the local grid: evaluate them in local mode
                tasks.append(
                    Task(
                        "baseline",
                        name,
                        layout,
                        None,
                        seed,
                        out / "baselines" / name,
                        sweep.trial_config(layout, "local", seed),
                        eval_spec(sweep, seed, False),
                    )
                )
    return tasks


def _config_differences(saved: dict, wanted: dict, prefix: str = "") -> list[str]:
    keys = []
    for k in sorted(set(saved) | set(wanted)):
        a, b = saved.get(k), wanted.get(k)
        if isinstance(a, dict) and isinstance(b, dict):
            keys += _config_differences(a, b, f"{prefix}{k}.")
        elif a != b:
            keys.append(f"{prefix}{k} ({a!r} there, {b!r} now)")
    return keys


def _training_differences(saved: ExperimentConfig, wanted: ExperimentConfig) -> list[str]:
    """What differs between two trials' configs, leaving out what does not change the
    training: its length (a resume extends a run), the sweep's name (a label), where it
    logs (`log`), and the network (`comm`) of a mode without a radio (all but ISM-Shared and CommNet,
    `ism_lab/methods.py`). Both go through the current model, so a default added to the
    code since is no difference."""
    saved_d, wanted_d = saved.model_dump(mode="json"), wanted.model_dump(mode="json")
    for d in (saved_d, wanted_d):
        d["ppo"]["max_steps"] = d["name"] = d["log"] = None
        if not METHODS[d["mode"]].radio:
            d["comm"] = None
        if d["mode"] != "commnet":
            d["ppo"].pop("message_size", None)  # shapes only a CommNet
    return _config_differences(saved_d, wanted_d)


def _schedule_difference(run: RunDir, task: Task) -> list[str]:
    """A trial trained with another schedule (or with one where none is wanted, or none
    where one is) is another trial."""
    kept = run.path / SCHEDULE_FILE
    saved = load_schedule(kept).to_yaml() if kept.is_file() else None
    return [] if saved == task.schedule else ["its schedule of changes"]


def reuse_trials(tasks: list[Task], source: Path) -> list[str]:
    """Copy into the output folder the trials another sweep's output folder `source`
    already trained to the end with the same config, so only their evaluation runs here.
    Returns the names copied."""
    copied = []
    for task, other in reusable_trials(tasks, source):
        shutil.copytree(other, task.folder, ignore=shutil.ignore_patterns(".*"))
        copied.append(task.name)
    return copied


def reusable_trials(tasks: list[Task], source: Path) -> list[tuple[Task, Path]]:
    """The trials `reuse_trials` would copy, each with the folder it would copy from;
    nothing is written."""
    found = []
    for task in tasks:
        other = Path(source) / task.folder.relative_to(task.folder.parent.parent)
        if task.kind != "trial" or task.folder.exists() or not other.is_dir():
            continue
        run = RunDir(other.name, other.parent)
        summary = run.read_summary()
        # a run ends at the first whole update past max_steps (2.5 M steps are 245 updates
        # of 10240, 2,508,800 steps), so its budget is its config's, not its step count
        if (
            summary.get("status") != "completed"
            or not run.policy_path.is_file()
            or int(summary.get("steps") or 0) < task.config.ppo.max_steps
        ):
            continue
        saved = validate_section(ExperimentConfig, run.read_start_config(), str(run.config_path))
        if (
            saved.ppo.max_steps != task.config.ppo.max_steps
            or _training_differences(saved, task.config)
            or _schedule_difference(run, task)
        ):
            continue
        found.append((task, other))
    return found


def _plan_trial(task: Task) -> str:
    run = RunDir(task.folder.name, task.folder.parent)
    if not run.exists():
        return "fresh"
    saved = validate_section(ExperimentConfig, run.read_start_config(), str(run.config_path))
    wanted = task.config
    # the length may grow (the trainer's resume extends a run), nothing else may change
    diffs = _training_differences(saved, wanted) + _schedule_difference(run, task)
    if diffs:
        raise UserError(
            f"{task.folder} was trained with another config ({'; '.join(diffs[:3])}); "
            "a sweep only continues its own trials: choose another --out"
        )
    if saved.ppo.max_steps > wanted.ppo.max_steps:
        raise UserError(
            f"{task.folder} is a trial of {saved.ppo.max_steps} steps, more than the "
            f"{wanted.ppo.max_steps} asked for; a report must not mix budgets: choose another --out "
            "or the same --steps"
        )
    summary = run.read_summary()
    task.steps_done = int(summary.get("steps") or 0)
    trained = (
        summary.get("status") == "completed" and run.policy_path.is_file() and task.steps_done >= wanted.ppo.max_steps
    )
    if trained:
        record = read_json(task.folder / EVAL_FILE)
        if record.get("spec") == task.eval_spec and record.get("policy_steps") == task.steps_done:
            return "skip"
        return "eval"
    if run.checkpoints():
        task.steps_done = int(run.checkpoints()[-1].stem.split("_")[-1])
        return "resume"
    task.steps_done = 0
    return "fresh"  # a start that never reached its first checkpoint: nothing worth keeping


def plan(sweep: Sweep, out: Path) -> list[Task]:
    tasks = tasks_of(sweep, out)
    for t in tasks:
        if t.kind == "trial":
            t.action = _plan_trial(t)
        else:
            record = read_json(t.folder / EVAL_FILE)
            t.action = "skip" if record.get("spec") == t.eval_spec else "fresh"
    return tasks


def payload(task: Task, threads: int) -> dict:
    """The task as plain values for a Ray worker (see ism_lab.sweep.trial.run_task)."""
    if task.action == "fresh" and task.folder.exists():
        shutil.rmtree(task.folder)  # a start that left no checkpoint (or stale baselines)
    files = {}
    if task.action in ("resume", "eval"):
        files = pack_folder(
            task.folder, checkpoints=task.action == "resume", at_steps=task.eval_spec.get("checkpoints", ())
        )
        files.pop(EVAL_FILE, None)
    train = {"fresh": "fresh", "resume": "resume"}.get(task.action) if task.kind == "trial" else None
    return {
        "kind": task.kind,
        "name": task.name,
        "config": task.config.model_dump(mode="json"),
        "train": train,
        "schedule": task.schedule,
        "eval": task.eval_spec,
        "files": files,
        "threads": threads,
    }
