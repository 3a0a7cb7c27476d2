"""A sweep's primary endpoint: the one number its verdict rests on, and the family of
comparisons it is corrected over, declared in the sweep file before anything runs.

    primary:
      question: Does any method beat Local-MARL in the office when walls block the view?
      measure: team_score          # evaluation: team score per episode of the trained policy
      robots: 4                    # with the training team
      actions: sampled
      policy: final                # the policy at the end of training (the lab evaluates no other)
      episodes: 50                 # per seed: eval.steps / the episode length, checked
      versus: local                # every other mode against this one, in each layout
      family: sweep                # Holm over all those comparisons ("layout": within each layout)
      declared_after_runs: false   # true only where the trials ran before this was written

Measures:
* `team_score`: the evaluation's team score per episode (Table II's), mode against `versus`;
* `final_reward`: the final average training reward per robot-episode (Table I's);
* `condition_change`: the score per robot-episode under each evaluation condition minus
  the same policies' under their own training settings, paired by seed (the sweep's
  `conditions`); no `versus`;
* `converged_budget`: a pilot's answer, the budget at which the training curves stop
  rising by the declared rule (`tail`, `gain`: the last `tail` of training gains under
  `gain` of the reward; `ism_lab/report/convergence.py`); no comparisons, no family.

The report (`ism_lab/report/primary.py`) leads with this endpoint, Holm-corrected over
the family, and labels everything else secondary. Command-line changes that narrow the
sweep (`--modes`, `--layouts`, `--eval-steps`) do not change the declaration: the report
names each way the run departs from it.
"""

from __future__ import annotations

from typing import Literal

from pydantic import Field, model_validator

from ism_lab.config import Mode, Strict

EVALUATION_MEASURES = ("team_score", "condition_change")
MEASURE_WORDS = {
    "team_score": "team score per episode of the team in the evaluation",
    "final_reward": "final average training reward per robot-episode (mean of the last windows)",
    "condition_change": "score per robot-episode under each evaluation condition minus the same policies' "
    "under their own training settings (paired by seed)",
    "converged_budget": "the budget from which the mean training curve over seeds stops rising by the stated rule",
}


class PrimaryEndpoint(Strict):
    question: str = Field(min_length=1, description="the question the sweep answers, in words")
    measure: Literal["team_score", "final_reward", "condition_change", "converged_budget"]
    robots: int | None = Field(None, ge=1, description="evaluation measures: the team size")
    actions: Literal["sampled", "deterministic"] | None = Field(None, description="evaluation measures")
    policy: Literal["final"] = Field("final", description="which policy: the one at the end of training")
    episodes: int | None = Field(None, ge=1, description="evaluation measures: episodes per seed (checked)")
    versus: Mode | None = Field(None, description="team_score, final_reward: the reference mode")
    family: Literal["sweep", "layout"] = Field("sweep", description="Holm over the whole sweep or each layout")
    tail: float | None = Field(None, gt=0, lt=1, description="converged_budget: the last part of training looked at")
    gain: float | None = Field(None, gt=0, lt=1, description="converged_budget: the most it may gain, of the reward")
    declared_after_runs: bool = Field(
        False,
        description="true for a sweep that ran before it declared this endpoint: its report calls the choice post hoc",
    )

    @model_validator(mode="after")
    def _complete(self) -> "PrimaryEndpoint":
        if self.measure in EVALUATION_MEASURES:
            missing = [k for k in ("robots", "actions", "episodes") if getattr(self, k) is None]
            if missing:
                raise ValueError(f"measure {self.measure!r} is an evaluation: declare its {', '.join(missing)}")
        else:
            extra = [k for k in ("robots", "actions", "episodes") if getattr(self, k) is not None]
            if extra:
                raise ValueError(f"measure {self.measure!r} is from training: {', '.join(extra)} do not apply")
        rule = [k for k in ("tail", "gain") if getattr(self, k) is None]
        if self.measure == "converged_budget":
            if rule:
                raise ValueError(f"measure 'converged_budget' needs its stopping rule: declare {', '.join(rule)}")
            if self.versus is not None:
                raise ValueError("measure 'converged_budget' compares no modes: no versus")
            return self
        if len(rule) < 2:
            raise ValueError("tail and gain are the stopping rule of measure 'converged_budget' only")
        if self.measure == "condition_change":
            if self.versus is not None:
                raise ValueError("measure 'condition_change' compares each policy with itself: no versus")
        elif self.versus is None:
            raise ValueError(f"measure {self.measure!r} compares modes: declare versus (the reference mode)")
        return self

    def words(self) -> str:
        """The endpoint as one line of a report."""
        parts = [MEASURE_WORDS[self.measure]]
        if self.measure in EVALUATION_MEASURES:
            parts.append(f"{self.robots} robots, {self.actions} actions, {self.episodes} episodes per seed")
        parts.append(f"{self.policy} policy")
        if self.versus:
            parts.append(f"each mode minus {self.versus}")
        if self.measure == "converged_budget":
            parts.append(f"rule: the last {self.tail:.0%} of training gains under {self.gain:.0%} of the reward")
        return "; ".join(parts)


def check_against(primary: PrimaryEndpoint, cfg, episode_length: int) -> list[str]:
    """How a sweep (after command-line changes) departs from its declared endpoint: one
    sentence per difference, empty when it runs as declared."""
    out = []
    if primary.versus and primary.versus not in cfg.modes:
        out.append(f"the reference mode {primary.versus!r} is not among the modes run")
    if primary.measure in EVALUATION_MEASURES:
        episodes = cfg.eval.steps / episode_length
        if episodes != primary.episodes:
            out.append(f"{episodes:g} episodes per seed were evaluated, not the declared {primary.episodes}")
        if primary.actions == "sampled" and not cfg.eval.sampled:
            out.append("sampled actions were declared but eval.sampled is false")
    return out


def check_declaration(primary: PrimaryEndpoint, cfg) -> None:
    """What a sweep file itself must get right (ValueError, reported with the file's
    name): the endpoint must be one this sweep measures."""
    if primary.versus and primary.versus not in cfg.modes:
        raise ValueError(f"primary.versus {primary.versus!r} is not one of the sweep's modes ({', '.join(cfg.modes)})")
    if primary.versus and len(cfg.modes) < 2:
        raise ValueError("primary.versus needs at least one other mode to compare with it")
    if primary.measure == "team_score" and primary.robots not in cfg.eval.robots:
        raise ValueError(f"primary.robots {primary.robots} is not one of eval.robots {cfg.eval.robots}")
    if primary.measure in EVALUATION_MEASURES and primary.actions == "sampled" and not cfg.eval.sampled:
        raise ValueError("primary.actions is 'sampled' but eval.sampled is false")
    if primary.measure == "condition_change":
        if not cfg.conditions:
            raise ValueError("primary.measure 'condition_change' needs conditions")
        teams = {c.robots for c in cfg.conditions}
        if primary.robots not in teams:
            raise ValueError(f"primary.robots {primary.robots} is not the conditions' team size ({sorted(teams)})")
