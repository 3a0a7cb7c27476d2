"""Configuration: pydantic models for the world, the ISM and an experiment, loaded from
YAML in `static_configs/` and overridable with dotted keys (`world.n_packages=30`).

Every number of SPEC.md is a default here, never a constant in code. Unknown keys, wrong
types and out-of-range values are refused with a message that names the field and file.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any, Literal, get_args

import yaml
from pydantic import BaseModel, ConfigDict, Field, ValidationError, field_validator, model_validator

# REPO_ROOT, STATIC_CONFIGS, read_yaml and validate_section stay importable from here
from ism_lab.files import (
    REPO_ROOT,  # noqa: F401
    STATIC_CONFIGS,
    format_validation_error,
    read_yaml,  # noqa: F401
    shipped_path,
    validate_section,  # noqa: F401
)
from ism_lab.errors import ConfigError, UserError
from ism_lab.layouts import load_layout
from ism_lab.methods import MODES  # noqa: F401  (the table of methods, ism_lab/methods.py)
from ism_lab.ppo_config import PPOConfig  # the ppo: section, in a file of its own (pure data, no torch)

MAX_TEAM = 64  # robots a world holds at most; the world refuses a bigger team from any edit too
Mode = Literal["local", "global", "shared", "mappo", "commnet"]
assert get_args(Mode) == MODES, "config.Mode must list ism_lab.methods.MODES"


class Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", validate_assignment=True, allow_inf_nan=False)


class RewardConfig(Strict):
    """Paper Eq. 1 (the values; the rule lives in `ism_lab/world/rewards.py`)."""

    package: float = 2.0
    trash_cleaned: float = 0.2
    robot_shot: float = -2.0
    trash_touched: float = -2.0


class LaserConfig(Strict):
    length: float = Field(25.0, gt=0, description="how far the beam's sphere travels from the robot's front")
    radius: float = Field(2.0, ge=0, description="radius of the beam's sphere (FoodCollector's SphereCast: 2)")
    freeze_decisions: int = Field(40, ge=0, description="decisions a shot robot stays frozen")


class SensingConfig(Strict):
    size: float = Field(20.0, gt=0, description="side of the square sensing area")
    cell: float = Field(2.0, gt=0, description="side of one cell of the local grid")
    occlusion: bool = Field(
        False,
        description="walls block the view: an object whose line of sight from the "
        "robot's centre crosses a wall is not observed (the paper: off)",
    )

    @model_validator(mode="after")
    def _whole_cells(self) -> "SensingConfig":
        cells = self.size / self.cell
        if abs(cells - round(cells)) > 1e-9:
            raise ValueError(f"size ({self.size}) must be a whole number of cells ({self.cell})")
        return self

    @property
    def cells(self) -> int:
        return int(round(self.size / self.cell))


class WorldConfig(Strict):
    floor: float = Field(
        100.0, gt=0, le=400, description="side of the square floor (the wall raster grows with its square)"
    )
    spawn_half: float = Field(45.0, gt=0, description="items and robots spawn in [-h, h]^2")
    n_robots: int = Field(4, ge=1, le=MAX_TEAM)
    n_packages: int = Field(25, ge=0, le=1000)
    n_trash: int = Field(10, ge=0, le=1000)
    robot_size: float = Field(2.0, gt=0)
    robot_mass: float = Field(10.0, gt=0)
    item_radius: float = Field(0.75, gt=0)
    physics_dt: float = Field(0.02, gt=0, le=0.1)
    physics_steps_per_decision: int = Field(5, ge=1, le=50)
    episode_length: int = Field(1000, ge=1, description="decisions per robot per episode")
    # Movement, per physics step, as FoodCollector's MoveAgent (SPEC section 3):
    #   firing: v *= laser_velocity_factor, push *= laser_move_factor; frozen: v *= frozen_velocity_factor
    #   if |v| > slowdown_speed: v *= slowdown_factor
    #   v = (v + accel * direction) * (1 - drag * physics_dt)         [then max_speed, if set]
    accel: float = Field(
        2.0, ge=0, description="velocity change per physics step along the action's direction (units/s)"
    )
    drag: float = Field(0.5, ge=0, description="linear drag (1/s): v *= 1 - drag * physics_dt every physics step")
    slowdown_speed: float = Field(5.0, ge=0, description="above this speed the soft slow-down acts (units/s)")
    slowdown_factor: float = Field(
        0.95, gt=0, le=1, description="v *= this every physics step while faster than slowdown_speed"
    )
    max_speed: float | None = Field(None, gt=0, description="hard speed cap (units/s); null: none, as FoodCollector")
    laser_move_factor: float = Field(0.5, ge=0, le=1, description="push scale while firing")
    laser_velocity_factor: float = Field(0.75, ge=0, le=1, description="v *= this every physics step while firing")
    frozen_velocity_factor: float = Field(
        1.0, ge=0, le=1, description="v *= this every physics step while frozen (1: coast, 0: stop at once)"
    )
    turn_speed_deg: float = Field(300.0, ge=0)
    respawn_delay: float = Field(0.0, ge=0, description="seconds before a used item reappears")
    laser: LaserConfig = LaserConfig()
    rewards: RewardConfig = RewardConfig()
    sensing: SensingConfig = SensingConfig()

    @model_validator(mode="after")
    def _fits(self) -> "WorldConfig":
        if self.spawn_half >= self.floor / 2:
            raise ValueError(f"spawn_half ({self.spawn_half}) must be inside the floor (< {self.floor / 2})")
        if self.sensing.size > self.floor:
            raise ValueError(f"sensing.size ({self.sensing.size}) is larger than the floor ({self.floor})")
        return self

    @property
    def decision_dt(self) -> float:
        return self.physics_dt * self.physics_steps_per_decision

    @property
    def turn_speed(self) -> float:
        return math.radians(self.turn_speed_deg)

    @property
    def top_speed(self) -> float:
        """Steady speed straight ahead at full push: the fixed point of one physics step
        (about 33 units/s with the defaults). Observations give velocity in this unit."""
        keep = max(0.0, 1.0 - self.drag * self.physics_dt)
        free = keep * self.accel / (1.0 - keep) if keep < 1.0 else math.inf
        if free > self.slowdown_speed and self.slowdown_factor < 1.0:
            # slowed every step above slowdown_speed; if that pulls it below, it hovers there
            free = max(keep * self.accel / (1.0 - keep * self.slowdown_factor), self.slowdown_speed)
        top = free if self.max_speed is None else min(free, self.max_speed)
        return top if math.isfinite(top) and top > 0 else 1.0


class ISMConfig(Strict):
    """Paper Sec. III-B: the Information Sharing Matrix."""

    grid: int = Field(10, ge=1, le=100)
    layers: list[Literal["robots", "packages", "trash"]] = ["robots", "packages", "trash"]
    # What the robots get of the counts (an ablation; the paper gives them the counts):
    # min(counts * scale, clip). clip 1: only "something is there".
    scale: float = Field(1.0, gt=0, description="the counts are multiplied by this in the observation")
    clip: float | None = Field(None, gt=0, description="and capped at this (null: not capped)")

    @model_validator(mode="after")
    def _layers(self) -> "ISMConfig":
        if not self.layers or len(set(self.layers)) != len(self.layers):
            raise ValueError("layers must be a non-empty list without repeats")
        return self


class CommConfig(Strict):
    """The network between the robots and the hub of ISM-Shared (`ism_lab/ism/hub.py`). The
    default is a perfect network: every robot's upload arrives at once and every robot
    gets the hub's matrix back, which is the paper's ISM-Shared."""

    drop: float = Field(0.0, ge=0, le=1, description="probability that a robot's upload is lost")
    delay: int = Field(0, ge=0, le=1000, description="decisions an upload takes to reach the hub")
    offline: list[int] = Field([], description="robots that never upload or receive (indices 0..N-1)")
    broadcast_drop: float = Field(
        0.0, ge=0, le=1, description="probability that the hub's matrix does not reach a robot (it keeps its last)"
    )
    max_age: int | None = Field(None, ge=0, description="decisions after which the hub forgets an upload; null: never")

    @model_validator(mode="after")
    def _offline(self) -> "CommConfig":
        if any(i < 0 for i in self.offline):
            raise ValueError(f"offline robots are indices 0..N-1, got {self.offline}")
        if len(set(self.offline)) != len(self.offline):
            raise ValueError(f"offline lists a robot twice: {self.offline}")
        return self

    @property
    def perfect(self) -> bool:
        return self.drop == 0 and self.delay == 0 and not self.offline and self.broadcast_drop == 0

    def team_problem(self, n_robots: int, team: str = "the team has") -> str | None:
        """What is wrong with these offline robots for a team of `n_robots`: one the team
        does not have, or None (`team`: how the message names the team's size)."""
        missing = [i for i in self.offline if i >= n_robots]
        if not missing:
            return None
        return f"comm.offline names robot {missing[0]}, but {team} {n_robots} robots (0..{n_robots - 1})"

    def check_team(self, n_robots: int) -> None:
        """Refuse offline robots the team does not have."""
        problem = self.team_problem(n_robots)
        if problem:
            raise UserError(problem)

    def for_team(self, n_robots: int) -> tuple["CommConfig", list[int]]:
        """The rule for a team that shrinks below an offline robot: the robots that leave
        take their offline marks with them (a mark for a robot that is not there means
        nothing). Returns the network for the new team and the marks that went."""
        left = [i for i in self.offline if i >= n_robots]
        if not left:
            return self, []
        return self.model_copy(update={"offline": [i for i in self.offline if i < n_robots]}), left

    def without_robot(self, index: int) -> "CommConfig":
        """Robot `index` left and the ones after it moved down one place: their offline
        marks move with them, and the one that left takes its own."""
        offline = [i - (i > index) for i in self.offline if i != index]
        return self if offline == self.offline else self.model_copy(update={"offline": offline})


LOGGERS = ("tensorboard", "csv", "wandb", "mlflow")  # ism_lab/rl/loggers.py, one tracker each
Logger = Literal["tensorboard", "csv", "wandb", "mlflow"]


class LogConfig(Strict):
    """Where a run's metrics go besides its own files (ism_lab/rl/loggers.py,
    docs/PACKAGE.md): nothing here changes what is learned, so a resume may change it and
    a sweep's `--reuse` ignores it."""

    loggers: list[Logger] = Field(["tensorboard"], description="trackers: tensorboard, csv, wandb, mlflow")
    project: str = Field(
        "ism-lab",
        min_length=1,
        description="the W&B project (MLflow: the experiment is the run's group, the experiment's or sweep's name)",
    )

    @field_validator("loggers")
    @classmethod
    def _once_each(cls, v: list[str]) -> list[str]:
        return list(dict.fromkeys(v))


class ExperimentConfig(Strict):
    name: str = "default"
    layout: str = "open"
    mode: Mode = "shared"
    seed: int = Field(0, ge=0)
    world: WorldConfig = WorldConfig()
    ism: ISMConfig = ISMConfig()
    comm: CommConfig = CommConfig()
    ppo: PPOConfig = PPOConfig()
    log: LogConfig = LogConfig()

    @model_validator(mode="after")
    def _team(self) -> "ExperimentConfig":
        problem = self.comm.team_problem(self.world.n_robots, team="world.n_robots is")
        if problem:
            raise ValueError(problem)
        if self.mode == "commnet" and self.ppo.num_layers < 2:
            raise ValueError(
                f"mode commnet needs ppo.num_layers >= 2 (the message of the first layer is read by "
                f"the second), got {self.ppo.num_layers}"
            )
        if self.mode == "commnet" and not self.ppo.shared_trunk:
            raise ValueError(
                "mode commnet needs ppo.shared_trunk true: its actor and critic read the same "
                "messages, sent by one trunk (docs/BASELINES.md)"
            )
        return self


def apply_overrides(data: dict, overrides: dict[str, Any]) -> dict:
    """Set dotted keys (`world.n_robots`) in a nested dict, creating levels as needed."""
    for dotted, value in overrides.items():
        node = data
        parts = dotted.split(".")
        for part in parts[:-1]:
            child = node.setdefault(part, {})
            if not isinstance(child, dict):
                raise ConfigError(f"override {dotted}: {part} is not a section")
            node = child
        node[parts[-1]] = value
    return data


def parse_set_option(items: list[str] | None) -> dict[str, Any]:
    """`--set key=value` pairs; values are parsed as YAML scalars (numbers, bools, lists)."""
    out: dict[str, Any] = {}
    for item in items or []:
        if "=" not in item:
            raise ConfigError(f"--set {item!r}: expected KEY=VALUE, e.g. world.n_packages=30")
        key, raw = item.split("=", 1)
        try:
            out[key.strip()] = yaml.safe_load(raw)
        except yaml.YAMLError:
            out[key.strip()] = raw
    return out


def load_experiment(path: str | Path | None = None, overrides: dict[str, Any] | None = None) -> ExperimentConfig:
    """Load an experiment YAML (default: static_configs/experiments/default.yaml)."""
    path = shipped_path(path) if path else STATIC_CONFIGS / "experiments" / "default.yaml"
    overrides = {k: v for k, v in (overrides or {}).items() if v is not None}
    data = apply_overrides(read_yaml(path), overrides)
    source = str(path) + (f" with overrides {', '.join(overrides)}" if overrides else "")
    try:
        cfg = ExperimentConfig.model_validate(data)
    except ValidationError as exc:
        raise ConfigError(format_validation_error(exc, source)) from None
    load_layout(cfg.layout, floor=cfg.world.floor)  # refuse an unknown or broken layout early
    return cfg
