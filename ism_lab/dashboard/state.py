"""What the user set in the dashboard: the one state the controls are drawn from and
the commands change (on the loop thread only, see server.py)."""

from __future__ import annotations

from dataclasses import dataclass, field

from ism_lab.config import CommConfig


@dataclass
class LiveState:
    """What the user set; the single source the controls are drawn from."""

    mode: str
    layout: str
    team_size: int
    seed: int
    paused: bool = False
    train_all: bool = False
    speed: float = 1.0
    tool: str = "package"
    overlay: str | None = None
    overlay_layer: str = "packages"
    checkpoint: str | None = None
    # ISM-Shared's network (CommConfig as plain values) and whether walls block the view
    comm: dict = field(default_factory=lambda: CommConfig().model_dump(mode="json"))
    occlusion: bool = False
