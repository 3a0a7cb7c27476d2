"""What a sweep runs: a YAML file (static_configs/experiments/paper.yaml) naming a base
experiment, the overrides every trial shares, the layouts x modes x seeds to train, how
to evaluate and how to report. Command-line flags replace parts of it.

Every trial's ExperimentConfig is the base experiment with the shared overrides plus its
own layout, mode and seed, loaded through `ism_lab.config.load_experiment`, so a sweep
trial is exactly what `ism-lab train` would train with the same settings.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal, get_args

from pydantic import Field, field_validator, model_validator

from ism_lab.config import (
    MODES,
    STATIC_CONFIGS,
    ExperimentConfig,
    Mode,
    Strict,
    load_experiment,
    read_yaml,
    validate_section,
)
from ism_lab.files import SHIPPED_ROOT, shipped_path
from ism_lab.interventions.schedule import Schedule, load_schedule
from ism_lab.sweep.conditions import ConditionsSection, condition_config, expand
from ism_lab.sweep.endpoint import EVALUATION_MEASURES, PrimaryEndpoint, check_against, check_declaration
from ism_lab.errors import UserError

QUICK_CONFIG = STATIC_CONFIGS / "experiments" / "paper_quick.yaml"
PAPER_CONFIG = STATIC_CONFIGS / "experiments" / "paper.yaml"


class EvalSection(Strict):
    robots: list[int] = Field([3, 4, 5], min_length=1, description="team sizes a policy trained with 4 runs with")
    steps: int = Field(50_000, ge=1, description="team decision steps per team size (ism_lab.rl.evaluate's unit)")
    n_envs: int = Field(50, ge=1, description="parallel worlds the steps are spread over")
    sampled: bool = Field(True, description="also evaluate with sampled actions (ML-Agents' default inference)")
    baselines: list[Literal["random", "greedy"]] = ["random", "greedy"]
    seed_offset: int = Field(100_000, ge=0, description="evaluation worlds of seed s use seed_offset + s")
    checkpoints: list[int] = Field(
        [],
        description="also evaluate each trial's checkpoint at these agent steps (e.g. [2500000], the paper's "
        "budget, beside the final policy of a longer run); each a multiple of ppo.checkpoint_interval",
    )

    @field_validator("checkpoints")
    @classmethod
    def _checkpoints(cls, v: list[int]) -> list[int]:
        if any(n < 1 for n in v):
            raise ValueError("every checkpoint's agent steps must be at least 1")
        return sorted(set(v))

    @field_validator("robots")
    @classmethod
    def _robots(cls, v: list[int]) -> list[int]:
        if any(n < 1 for n in v):
            raise ValueError("every team size must be at least 1")
        return sorted(set(v))


class ReportSection(Strict):
    final_windows: int = Field(3, ge=1, description="final reward = mean of the last K windows with episodes")
    bootstrap_samples: int = Field(10_000, ge=100, description="resamples of the IQM's BCa interval")
    confidence: float = Field(0.95, gt=0, lt=1)
    actions: Literal["sampled", "deterministic"] = Field("sampled", description="trained-policy rows of Table II")


class SweepConfig(Strict):
    name: str = "paper"
    experiment: str = Field("default.yaml", description="base experiment YAML, relative to this file")
    overrides: dict[str, Any] = {}
    layouts: list[str] = Field(["open", "simple_walls", "office"], min_length=1)
    modes: list[Mode] = Field(list(get_args(Mode)), min_length=1)
    seeds: int = Field(5, ge=1, description="seeds first_seed .. first_seed + seeds - 1")
    first_seed: int = Field(0, ge=0)
    eval: EvalSection = EvalSection()
    conditions: list[ConditionsSection] = Field([], description="evaluation conditions (ism_lab/sweep/conditions.py)")
    report: ReportSection = ReportSection()
    primary: PrimaryEndpoint | None = Field(None, description="the declared primary endpoint (sweep/endpoint.py)")
    schedule: str | None = Field(
        None,
        description="a schedule (YAML, docs/COMMAND_LINE.md) every trial trains with, relative to this file; "
        "null: none. Two sweeps alike but for it compare with and without over the same seeds",
    )

    @field_validator("conditions", mode="before")
    @classmethod
    def _one_or_more(cls, v):
        return [v] if isinstance(v, dict) else (v or [])

    @model_validator(mode="after")
    def _consistent(self) -> "SweepConfig":
        if self.report.actions == "sampled" and not self.eval.sampled:
            raise ValueError("report.actions is 'sampled' but eval.sampled is false")
        if self.primary is None:
            raise ValueError(
                "the sweep declares no primary endpoint: add a `primary:` section naming the one "
                "measure its verdict rests on and the family of comparisons it is corrected over "
                "(ism_lab/sweep/endpoint.py; e.g. static_configs/experiments/paper.yaml)"
            )
        for key in ("name", "layout", "mode", "seed"):
            if key in self.overrides:
                raise ValueError(f"overrides may not set {key!r}: the sweep sets it per trial")
        return self


def layout_stem(layout: str) -> str:
    return Path(layout).stem


def portable_name(path: str | Path, out: str | Path) -> str:
    """How a report names a file: relative to the repository, or to the installed
    package, for the shipped ones (`static_configs/...`) or to the output folder, never by where this machine keeps them. A file outside both
    goes by its name alone (its content is in sweep.json either way)."""
    path = Path(path).expanduser()
    full = path.resolve() if path.is_absolute() or path.exists() else (SHIPPED_ROOT / path).resolve()
    for base in (Path(out).resolve(), SHIPPED_ROOT):
        try:
            return full.relative_to(base).as_posix()
        except ValueError:
            continue
    return full.name


def _portable(value, out: str | Path):
    """A description with every absolute path of an existing file in it (a user's own
    sweep file may name its experiment or a layout that way) named by portable_name."""
    if isinstance(value, dict):
        return {k: _portable(v, out) for k, v in value.items()}
    if isinstance(value, list):
        return [_portable(v, out) for v in value]
    if isinstance(value, str) and value.startswith("/") and Path(value).exists():
        return portable_name(value, out)
    return value


@dataclass
class Sweep:
    """A resolved sweep: the config after command-line changes, ready to make trials."""

    config: SweepConfig
    source: Path
    experiment_path: Path
    departures: list[str] = field(default_factory=list)  # how this run departs from its declared endpoint
    schedule: Schedule | None = None  # the changes every trial makes (config.schedule, loaded)

    @property
    def seeds(self) -> list[int]:
        return list(range(self.config.first_seed, self.config.first_seed + self.config.seeds))

    def trial_config(self, layout: str, mode: str, seed: int) -> ExperimentConfig:
        overrides = {**self.config.overrides, "name": self.config.name, "layout": layout, "mode": mode, "seed": seed}
        return load_experiment(self.experiment_path, overrides=overrides)

    @property
    def max_steps(self) -> int:
        return self.trial_config(self.config.layouts[0], self.config.modes[0], self.seeds[0]).ppo.max_steps

    def describe(self, out: str | Path) -> dict:
        """Everything that decides the numbers, for sweep.json and the report (files named
        relative to the repository or the output folder `out`)."""
        return _portable(
            {
                "name": self.config.name,
                "config_file": portable_name(self.source, out),
                "experiment_file": portable_name(self.experiment_path, out),
                "sweep": self.config.model_dump(mode="json"),
                "seeds_list": self.seeds,
                "max_steps": self.max_steps,
                "primary_departures": self.departures,
                "schedule": [
                    {"step": e.step, "change": e.change.event()}
                    for e in (self.schedule.entries if self.schedule else [])
                ],
                "experiment": self.trial_config(self.config.layouts[0], self.config.modes[0], self.seeds[0]).model_dump(
                    mode="json"
                ),
            },
            out,
        )


def _resolve_experiment(source: Path, experiment: str) -> Path:
    path = Path(experiment)
    if not path.is_absolute() and (source.parent / path).is_file():
        return source.parent / path
    return path


def load_sweep(
    path: str | Path | None = None,
    *,
    quick: bool = False,
    seeds: int | None = None,
    steps: int | None = None,
    layouts: list[str] | None = None,
    modes: list[str] | None = None,
    eval_steps: int | None = None,
    overrides: dict | None = None,
    schedule: str | None = None,
) -> Sweep:
    """Read a sweep file (default paper.yaml; --quick: paper_quick.yaml) and apply the
    command-line changes (`overrides`: experiment keys for every trial, on top of the
    file's; `schedule`: a schedule file for every trial, "none" for none, in place of the
    file's); refuse bad input with one clear message before anything runs."""
    if quick and path is not None:
        raise UserError("--quick runs its own tiny config; give either --quick or --config, not both")
    source = shipped_path(path) if path is not None else (QUICK_CONFIG if quick else PAPER_CONFIG)
    data = read_yaml(source)
    declared = validate_section(SweepConfig, data, str(source))  # the file as written, before any flag
    try:
        check_declaration(declared.primary, declared)
    except ValueError as exc:
        raise UserError(f"{source}: {exc}") from None
    if seeds is not None:
        if seeds < 1:
            raise UserError(f"--seeds must be at least 1 (got {seeds})")
        data["seeds"] = seeds
    if steps is not None:
        if steps < 1:
            raise UserError(f"--steps must be at least 1 (got {steps})")
        data["overrides"] = {**(data.get("overrides") or {}), "ppo.max_steps": steps}
    if overrides:
        data["overrides"] = {**(data.get("overrides") or {}), **overrides}
    if eval_steps is not None:
        if eval_steps < 1:
            raise UserError(f"--eval-steps must be at least 1 (got {eval_steps})")
        data["eval"] = {**(data.get("eval") or {}), "steps": eval_steps}
    if modes:
        bad = [m for m in modes if m not in MODES]
        if bad:
            raise UserError(f"unknown mode {bad[0]!r}; use one of: {', '.join(MODES)}")
        data["modes"] = list(dict.fromkeys(modes))
    if layouts:
        data["layouts"] = list(dict.fromkeys(layouts))
    if schedule is not None:
        data["schedule"] = None if schedule == "none" else str(Path(schedule).resolve())
    cfg = validate_section(SweepConfig, data, str(source))
    sweep = Sweep(cfg, source, _resolve_experiment(source, cfg.experiment))
    if cfg.schedule is not None:
        sweep.schedule = load_schedule(_resolve_experiment(source, cfg.schedule))

    from ism_lab.layouts import load_layout

    stems: dict[str, str] = {}
    for layout in cfg.layouts:
        load_layout(layout)  # an unknown layout: the one message that lists the available ones
        stem = layout_stem(layout)
        if stem in stems:
            raise UserError(
                f"layouts {stems[stem]!r} and {layout!r} have the same name {stem!r}; "
                "run folders are named by it, so rename one file"
            )
        stems[stem] = layout
    # the whole experiment once, so a bad base file or override fails here, not in a task
    first = sweep.trial_config(cfg.layouts[0], cfg.modes[0], sweep.seeds[0])
    from ism_lab.rl.trainer import check_trainable

    for mode in cfg.modes:  # and what each method needs to learn (CommNet: messages that can arrive)
        check_trainable(sweep.trial_config(cfg.layouts[0], mode, sweep.seeds[0]))
    if sweep.schedule is not None:  # and the schedule on every layout (positions, walls, teams)
        for layout in cfg.layouts:
            sweep.schedule.check(sweep.trial_config(layout, cfg.modes[0], sweep.seeds[0]))
    from ism_lab.rl.loggers import check_loggers

    check_loggers(first.log.loggers)
    for cond in expand(cfg.conditions):  # and every evaluation condition
        c = condition_config(first, {**cond["set"], "world.n_robots": cond["robots"]})
        load_layout(c.layout, floor=c.world.floor)
    # the declaration against the file as written (a --set may change the episode length: a departure)
    as_written = Sweep(declared, source, _resolve_experiment(source, declared.experiment))
    length = as_written.trial_config(declared.layouts[0], declared.modes[0], as_written.seeds[0]).world.episode_length
    if declared.primary.measure in EVALUATION_MEASURES and declared.eval.steps / length != declared.primary.episodes:
        raise UserError(
            f"{source}: primary.episodes is {declared.primary.episodes} but eval.steps "
            f"{declared.eval.steps} / episode length {length} gives {declared.eval.steps / length:g}"
        )
    for at in cfg.eval.checkpoints:  # a checkpoint the trials will have written, before the end
        if at % first.ppo.checkpoint_interval or at >= first.ppo.max_steps:
            raise UserError(
                f"{source}: eval.checkpoints asks for the checkpoint at {at:,} agent steps, but the trials write "
                f"one every ppo.checkpoint_interval = {first.ppo.checkpoint_interval:,} and end at "
                f"ppo.max_steps = {first.ppo.max_steps:,}: give multiples of the interval below the budget"
            )
        written = (first.ppo.max_steps - at) // first.ppo.checkpoint_interval + 1  # it and those after it
        if written > first.ppo.keep_checkpoints:
            raise UserError(
                f"{source}: eval.checkpoints asks for the checkpoint at {at:,} agent steps, but a trial keeps "
                f"only its newest ppo.keep_checkpoints = {first.ppo.keep_checkpoints} and writes {written} from "
                f"there to the end: set ppo.keep_checkpoints to at least {written}"
            )
    sweep.departures = check_against(declared.primary, cfg, first.world.episode_length)
    if first.ppo.torch_threads is None:
        # a trial declares the CPUs it uses to Ray, so the number of threads must be known
        cfg.overrides = {**cfg.overrides, "ppo.torch_threads": 1}
    return sweep


def threads_per_task(sweep: Sweep) -> int:
    """The CPUs a trial declares to Ray: its torch threads, twice for an async trial (the
    learner and its collector process each run that many)."""
    cfg = sweep.trial_config(sweep.config.layouts[0], sweep.config.modes[0], sweep.seeds[0])
    return int(cfg.ppo.torch_threads or 1) * (2 if cfg.ppo.pipeline == "async" else 1)
