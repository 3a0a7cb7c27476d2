"""What the user set in the dashboard: the one state the controls are drawn from and
the commands change (on the loop thread only, see server.py).

`view` names what the scene shows, for `describe()`, tests and scripts: the kind of the
view object on screen (views.py; `stage.Stage.shown` is the object the loop steps and
draws, and nothing compares this name):

    training   the live world run by the latest weights of the mode on screen (trainers)
    watching   a policy of the catalog (a watched run, a sweep's run, a baseline) playing
               in a world of its own experiment
    arena      two to four policies on floors built alike, in lockstep
    replay     a recording, on its timeline
"""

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
    tool_target: str = "both"  # the World tab's tools act on: "both", "live" or "training" (worlds)
    schedule_file: str | None = None  # the schedule the World tab plays
    overlay: str | None = None
    overlay_layer: str = "packages"
    checkpoint: str | None = None
    # ISM-Shared's network (CommConfig as plain values) and whether walls block the view
    comm: dict = field(default_factory=lambda: CommConfig().model_dump(mode="json"))
    occlusion: bool = False
    # What the scene shows (the module's docstring; written by stage.Stage.show); the theatre's settings.
    view: str = "training"
    theatre: TheatreState = field(default_factory=lambda: TheatreState())


@dataclass
class TheatreState:
    """The Runs, Arena and replay controls' settings."""

    training_started: bool = True  # False with --watch until the user asks for training
    # the Runs tab: the listing's filters and order, and the policy picked in it
    filter_layout: str | None = None
    filter_mode: str | None = None
    sort: str = "name"
    selected: str | None = None  # a catalog key
    watching: str | None = None  # the key of the policy on screen (view "watching")
    robots: int | None = None  # team of the watched world and the arena's floors (None: the policy's own)
    world_seed: int = 0  # seed of the watched world and the arena's floors
    arena: list[str] = field(default_factory=list)  # the arena's picks (keys), 2 to 4
    arena_ism_floor: int = 0  # which arena floor (or recorded floor) the ISM panel shows
    arena_layout: str | None = None  # None: the policies' own (they must agree)
    recording: str | None = None  # file name of the recording being written, None when not recording
    replay: str | None = None  # the recording on the timeline (view "replay")
    replay_speed: float = 1.0
    replay_playing: bool = False
    replay_decision: int = 0  # the decision on screen
    deterministic: bool = False  # most likely actions instead of sampled ones (watched world, arena)
    # the Export tab's video of the scene
    video_format: str = "mp4"
    video_decisions: int = 300
    video_ism: bool = False
    recording_selected: str | None = None  # the recordings list's pick
