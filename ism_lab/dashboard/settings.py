"""`static_configs/dashboard.yaml`: what `ism-lab serve` starts with and how fast it
refreshes. Validated like every other config (unknown keys and bad values refused)."""

from __future__ import annotations

from pathlib import Path

from pydantic import Field

from ism_lab.config import STATIC_CONFIGS, Logger, Mode, Strict, read_yaml, validate_section
from ism_lab.files import CHECKOUT, shipped_path
from ism_lab.layouts import available_layouts
from ism_lab.methods import METHODS

DEFAULT_PATH = STATIC_CONFIGS / "dashboard.yaml"
GUI_MAX_TEAM = 16  # SPEC section 1: any N from 1 to at least 16; the GUI offers exactly that (a world
#                   holds up to config.MAX_TEAM robots, for code and sweeps)
VIDEO_FORMATS = {"mp4": ".mp4", "gif": ".gif"}  # the Export tab's video: format -> file suffix
MAX_VIDEO_DECISIONS = 3_000  # the longest video of the live scene (5 minutes at real time)

# GUI labels <-> config names of the modes, in the order the GUI lists them: the method
# table's names, as the reports and `ism-lab compare` print them
MODE_LABELS = {name: m.label for name, m in METHODS.items()}
# the World tab's click tools and floor overlays: label -> the value a command carries
TOOLS = {
    "Place package": "package",
    "Place trash": "trash",
    "Place robot": "robot",
    "Remove nearest": "remove",
    "Robot offline / online": "offline",
}
# what the World tab's tools act on (the default: both, so a click reaches the trainer and is seen)
TOOL_TARGETS = {
    "Live and training worlds": "both",
    "Live world only": "live",
    "Training worlds only": "training",
}
OVERLAYS = {"Off": None, "ISM-Global": "global", "ISM-Shared": "shared"}
PAPER_LAYOUTS = ("open", "simple_walls", "office")  # listed first, in the paper's order


def layout_label(name: str) -> str:
    """A layout's name as the GUI writes it ("simple_walls" -> "simple walls"); a path as it is."""
    return name if "/" in name else name.replace("_", " ")


def layout_labels(*also: str | None) -> dict[str, str]:
    """Every layout the dashboard offers, name -> label: those in static_configs/layouts/
    (the paper's three first, then a user's own), read when asked, and `also` (a layout
    given as a path to `serve --layout`) where it is not among them."""
    names = available_layouts()
    ordered = [n for n in PAPER_LAYOUTS if n in names] + [n for n in names if n not in PAPER_LAYOUTS]
    ordered += [a for a in dict.fromkeys(also) if a and a not in ordered]
    return {n: layout_label(n) for n in ordered}


class DashboardConfig(Strict):
    experiment: str = "static_configs/experiments/default.yaml"
    runs_dir: str = "runs/dashboard"
    mode: Mode = "shared"
    layout: str = "open"
    team_size: int = Field(4, ge=1, le=GUI_MAX_TEAM)
    seed: int = Field(0, ge=0)
    target_steps: int = Field(2_500_000, ge=1)
    train_all_modes: bool = False
    start_modes: list[Mode] = ["shared"]
    watch_speed: float = Field(1.0, gt=0, le=64)
    scene_hz: float = Field(30.0, gt=0, le=120)
    ism_hz: float = Field(5.0, gt=0, le=60)
    plot_hz: float = Field(2.0, gt=0, le=30)
    weights_every_s: float = Field(2.0, gt=0)
    trainer_threads: int | None = Field(None, ge=1)
    # 0: the trainer takes a full share of the CPU (a session of its own); up to 19 it
    # gives way to the server and the browser (trainer_process.give_way)
    trainer_nice: int = Field(0, ge=0, le=19)
    # where the trainers' runs log besides their folders (ism_lab/rl/loggers.py), as
    # `ism-lab train --logger`; null: the experiment's log.loggers (tensorboard)
    loggers: list[Logger] | None = None

    def resolve(self, path: str) -> Path:
        """Relative paths in the file are relative to the repository root, so the
        same file works from any working directory; from an installed package (no
        repository) `static_configs/...` is the package's, other paths the current folder's."""
        p = Path(path)
        if p.is_absolute():
            return p
        return CHECKOUT / p if CHECKOUT is not None else shipped_path(p)


def load_dashboard_config(path: str | Path | None = None, overrides: dict | None = None) -> DashboardConfig:
    path = Path(path) if path else DEFAULT_PATH
    data = read_yaml(path)
    data.update(overrides or {})
    return validate_section(DashboardConfig, data, str(path))
