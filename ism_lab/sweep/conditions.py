"""Evaluation conditions of a sweep: every trained policy of the chosen modes, run again
under other settings than it was trained with. A sweep file's `conditions:` section is
one group or a list of them:

    conditions:
      - grid:                      # every combination is one condition
          comm.drop: [0, 0.25, 0.5, 0.75, 0.9]
          comm.delay: [0, 5, 20]
        modes: [shared]            # which trials get them (default: every mode)
        robots: 4                  # team size they run with
      - grid: {layout: [open, simple_walls, office, warehouse_aisles]}

A condition is a set of experiment keys (dotted, as `--set` takes them: `comm.*`,
`world.*`, `ism.*`, `layout`) laid over the trial's own config; the policy, its mode and
its seed stay. Each is evaluated like Table II (eval.steps team decision steps over
eval.n_envs worlds, on the evaluation seed), with the actions `report.actions` names, and
written into the trial's eval.json beside the ordinary rows.
"""

from __future__ import annotations

import itertools
import json
from typing import Any

from pydantic import Field, field_validator

from ism_lab.config import MAX_TEAM, Mode, Strict

FIXED = ("mode", "seed", "name")  # what makes the trial the trial


class ConditionsSection(Strict):
    grid: dict[str, list[Any]] = Field(..., min_length=1, description="experiment key -> values; all combinations")
    modes: list[Mode] | None = Field(None, description="the trials' modes that get the conditions (default: all)")
    robots: int = Field(4, ge=1, le=MAX_TEAM, description="team size under every condition")

    @field_validator("grid")
    @classmethod
    def _keys(cls, grid: dict) -> dict:
        for key, values in grid.items():
            if key in FIXED or key.startswith("ppo."):
                raise ValueError(
                    f"conditions cannot change {key!r}: it is part of the trained trial, not of where it is evaluated"
                )
            if not values:
                raise ValueError(f"conditions.grid.{key} lists no values")
        return grid


def groups(sections) -> list[ConditionsSection]:
    """The condition groups of a sweep config or an evaluation spec (None, one, or a list)."""
    if sections is None:
        return []
    if isinstance(sections, (dict, ConditionsSection)):
        sections = [sections]
    return [s if isinstance(s, ConditionsSection) else ConditionsSection.model_validate(s) for s in sections]


def expand(sections) -> list[dict]:
    """Every condition of every group as {"name", "set": {key: value}, "robots", "modes"},
    in grid order."""
    out = []
    for section in groups(sections):
        keys = list(section.grid)
        for values in itertools.product(*(section.grid[k] for k in keys)):
            settings = dict(zip(keys, values))
            out.append({"name": name_of(settings), "set": settings, "robots": section.robots, "modes": section.modes})
    return out


def name_of(settings: dict) -> str:
    return ", ".join(f"{k}={json.dumps(v) if not isinstance(v, str) else v}" for k, v in settings.items())


def for_mode(sections, mode: str | None) -> list[dict]:
    """The groups (as plain dicts) that a trial of `mode` is evaluated under."""
    return [g.model_dump(mode="json") for g in groups(sections) if g.modes is None or mode in g.modes]


def condition_config(cfg, settings: dict):
    """The trial's ExperimentConfig with the condition's keys laid over it (validated)."""
    from ism_lab.config import ExperimentConfig, apply_overrides, validate_section

    data = apply_overrides(cfg.model_dump(mode="json"), dict(settings))
    return validate_section(ExperimentConfig, data, f"condition {name_of(settings)}")


def run_conditions(cfg, net, spec: dict, deterministic: bool):
    """Yield one result row per condition for a trained network (see module docstring):
    the row of `ism_lab.rl.evaluate.rollout_totals` with the condition's name and settings."""
    import torch

    from ism_lab.rl.evaluate import TrainedPolicy, rollout_totals
    from ism_lab.layouts import load_layout

    for cond in expand(spec["conditions"]):
        c = condition_config(cfg, {**cond["set"], "world.n_robots": cond["robots"]})
        load_layout(c.layout, floor=c.world.floor)  # an unknown layout: one clear message
        torch.manual_seed(spec["seed"])
        policy = TrainedPolicy(net, deterministic=deterministic)
        row = rollout_totals(
            policy,
            c,
            layout=c.layout,
            mode=cfg.mode,
            n_robots=cond["robots"],
            steps=spec["steps"],
            seed=spec["seed"],
            n_envs=spec["n_envs"],
        )
        yield {
            "condition": cond["name"],
            "set": cond["set"],
            "policy": "trained",
            "actions": "deterministic" if deterministic else "sampled",
            **row,
        }
