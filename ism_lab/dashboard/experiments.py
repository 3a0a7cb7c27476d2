"""The experiment the dashboard trains and plays with, built from its state: one home
for what the trainers are started with, what a scripted policy plays on, and the check
that an experiment can run a mode before the mode is shown or trained."""

from __future__ import annotations

from typing import TYPE_CHECKING

from ism_lab.config import CommConfig, ExperimentConfig, validate_section
from ism_lab.dashboard.settings import MODE_LABELS

if TYPE_CHECKING:
    from ism_lab.dashboard.state import LiveState


class Experiments:
    def __init__(self, base: ExperimentConfig, state: LiveState) -> None:
        self.base = base  # the experiment the dashboard started from
        self.state = state
        self.copied: dict[str, ExperimentConfig] = {}  # a mode trained from a copied run keeps its experiment

    def for_mode(self, mode: str) -> ExperimentConfig:
        """The experiment `mode` trains and plays with here: the dashboard's (after "Train
        from here", that run's own) with the mode's team size, layout, network and
        occlusion (as its trainer runs them: a schedule changes them in one mode) and the
        dashboard's seed. Validated, since a copy with fields changed is not: an experiment that
        cannot run a mode (a CommNet needs two layers) is refused with the reason."""
        base = self.copied.get(mode, self.base)
        s = self.state.settings[mode]  # what the mode's trainer runs with (state.py)
        sensing = base.world.sensing.model_copy(update={"occlusion": s.occlusion})
        world = base.world.model_copy(update={"n_robots": s.team_size, "sensing": sensing})
        exp = base.model_copy(
            update={
                "mode": mode,
                "layout": s.layout,
                "seed": self.state.seed,
                "world": world,
                "comm": CommConfig(**s.comm),
            }
        )
        return validate_section(
            ExperimentConfig, exp.model_dump(mode="json"), f"the experiment {MODE_LABELS[mode]} would run with here"
        )

    def training(self) -> ExperimentConfig:
        """The training world's: what a built-in scripted policy plays on."""
        return self.for_mode(self.state.mode)
