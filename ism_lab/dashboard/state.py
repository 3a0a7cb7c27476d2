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

from copy import deepcopy
from dataclasses import asdict, dataclass, field, replace

from ism_lab.config import MODES, CommConfig

# `Trainer.setting()`'s names (a checkpoint's "setting") -> TrainingSetting's
FROM_TRAINER = {"n_robots": "team_size", "layout": "layout", "comm": "comm", "occlusion": "occlusion"}


@dataclass(frozen=True)
class TrainingSetting:
    """What one mode's training worlds run with of what the controls and a schedule
    change: the team, the layout, ISM-Shared's network (CommConfig as plain values) and
    whether walls block the view."""

    team_size: int
    layout: str
    comm: dict = field(default_factory=lambda: CommConfig().model_dump(mode="json"))
    occlusion: bool = False

    def adopted(self, trainer: dict) -> TrainingSetting:
        """This setting with what a trainer reported of its own (`Trainer.setting()`'s
        names, all of it or the part a change changed)."""
        return replace(self, **{FROM_TRAINER[k]: deepcopy(v) for k, v in trainer.items()})


class _OfTheModeOnScreen:
    """A field of the mode on screen's `TrainingSetting`, read as the state's own. Set,
    it is set for every mode: a change made with the controls goes to every trainer
    (`trainers.broadcast`), and a mode not training yet starts with it. A change that
    landed in one mode's training worlds alone is that mode's (`LiveState.adopt`)."""

    def __set_name__(self, owner, name: str) -> None:
        self.name = name

    def __get__(self, state, owner=None):
        return self if state is None else getattr(state.settings[state.mode], self.name)

    def __set__(self, state, value) -> None:
        state.settings = {m: replace(s, **{self.name: deepcopy(value)}) for m, s in state.settings.items()}


@dataclass
class LiveState:
    """What the user set; the single source the controls are drawn from.

    Each mode's training setting is in `settings` (and nowhere else); `team_size`,
    `layout`, `comm` and `occlusion` are the mode on screen's, which the controls show."""

    mode: str
    seed: int
    settings: dict[str, TrainingSetting]  # each mode's (see `_OfTheModeOnScreen`)
    paused: bool = False
    train_all: bool = False
    speed: float = 1.0
    tool: str = "package"
    tool_target: str = "both"  # the World tab's tools act on: "both", "live" or "training" (worlds)
    schedule_file: str | None = None  # the schedule the World tab plays
    overlay: str | None = None
    overlay_layer: str = "packages"
    checkpoint: str | None = None
    # What the scene shows (the module's docstring; written by stage.Stage.show); the theatre's settings.
    view: str = "training"
    theatre: TheatreState = field(default_factory=lambda: TheatreState())

    team_size = _OfTheModeOnScreen()
    layout = _OfTheModeOnScreen()
    comm = _OfTheModeOnScreen()  # ISM-Shared's network (CommConfig as plain values)
    occlusion = _OfTheModeOnScreen()  # whether walls block the view

    @classmethod
    def start(cls, mode: str, layout: str, team_size: int, seed: int, **rest) -> LiveState:
        """The state at the start: every mode with the same team and layout (the
        experiment's network and occlusion: `comm`, `occlusion` in `rest`)."""
        setting = TrainingSetting(team_size, layout, **{k: rest.pop(k) for k in ("comm", "occlusion") if k in rest})
        return cls(mode=mode, seed=seed, settings={m: setting for m in MODES}, **rest)

    @property
    def setting(self) -> TrainingSetting:
        """The mode on screen's training setting."""
        return self.settings[self.mode]

    def adopt(self, mode: str, setting: TrainingSetting) -> None:
        """`mode`'s training worlds now run with `setting` (a change landed in them alone)."""
        self.settings = {**self.settings, mode: setting}

    def plain(self) -> dict:
        """Plain values (describe(), an export's settings): every field, and the mode on
        screen's setting as the state's own."""
        return {**asdict(self), **asdict(self.setting)}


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
