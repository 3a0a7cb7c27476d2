"""What a person (or a schedule) can change while a team trains: one pydantic model per
change, told apart by `kind`, in the same words as the run's events.jsonl.

    team_size {value}          the team grows or shrinks (robots that leave take their offline marks)
    layout {value}             another floor plan
    comm {drop, delay, ...}    ISM-Shared's network: only the fields given change
    occlusion {value}          walls block the view, or not
    offline {robot} / online {robot}   a robot stops (starts again) uploading and receiving
    place {object, x, y}       a package, a trash or a robot at that floor position in every world
    remove {object, x, y}      the package (trash) nearest the position, in every world
    remove {object: robot, robot}      robot number `robot` leaves the team
    respawn_items {}           every item of every world at a new random free point
    help_idle {object, distance}   a person's help: an item moved to within sight of each
                               robot that has none in reach, in every world

Where a change lands is the same everywhere (`ism-lab train --schedule`, the dashboard's
live changes and its World tab): between two updates, before the next rollout
(`rl/trainer.py`, `Trainer.apply`). A change of team, layout or robots rebuilds the
worlds, so their episodes start again; a network, occlusion, placement, removal or
respawn changes the running worlds, whose episodes go on.

Each change checks itself against the setting it lands in (`Setting`: the team, the
layout, the floor, the offline robots) before anything is changed, says what it asks of
the trainer's config (`reconfigure`), and edits the worlds (`edit`) where it is an edit.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import Annotated, Literal, Union

from pydantic import BaseModel, ConfigDict, Field, TypeAdapter, create_model, model_validator

from ism_lab.config import MAX_TEAM, CommConfig
from ism_lab.env.batch_edits import Landed
from ism_lab.errors import UserError
from ism_lab.layouts import Layout, load_layout
from ism_lab.world.batch_world import robot_radius
from ism_lab.world.editing import check_point_on

# keys an event carries besides its change (when and how it landed); `change_from_event` drops them
EVENT_ONLY = (
    "step",
    "wall_time",
    "time",
    "worlds",
    "skipped",
    "why",
    "scheduled",
    "entry",
    "target",
    "reason",
    "source",
)


@dataclass(frozen=True)
class Setting:
    """What a change is checked against: the run as it is where the change lands."""

    n_robots: int
    layout: str
    floor: float
    offline: tuple[int, ...]
    robot_clearance: float  # a robot's distance from every wall
    item_clearance: float

    @classmethod
    def of(cls, cfg) -> Setting:
        """The setting of an ExperimentConfig (the trainer's now, or a schedule's start)."""
        return cls(
            cfg.world.n_robots,
            cfg.layout,
            cfg.world.floor,
            tuple(cfg.comm.offline),
            robot_radius(cfg.world),
            cfg.world.item_radius,
        )

    def floor_plan(self) -> Layout:
        return load_layout(self.layout, floor=self.floor)

    def robot(self, i: int) -> None:
        if not 0 <= i < self.n_robots:
            raise UserError(f"no robot {i}: the team has {self.n_robots} robots (0..{self.n_robots - 1}) here")


class _Change(BaseModel):
    model_config = ConfigDict(extra="forbid", allow_inf_nan=False, frozen=True)

    def check(self, s: Setting) -> None:
        """Refuse (UserError) a change that cannot land in this setting."""

    def after(self, s: Setting) -> Setting:
        """The setting once this change has landed."""
        return s

    def reconfigure(self, cfg) -> dict:
        """What it asks of the trainer's config: `Trainer.reconfigure`'s arguments."""
        return {}

    def edits_worlds(self) -> bool:
        """Whether it edits the running worlds (`edit`), besides any change of the config."""
        return False

    def edit(self, env):
        """Edit the running worlds (a `BatchEnv`) after `reconfigure`; the `Landed`, or None."""
        return None

    def label(self) -> str:
        """A few words for a curve's mark, TensorBoard and the Runs tab."""
        fields = self.model_dump(exclude={"kind"})
        return " ".join([self.kind] + [f"{k}={v}" for k, v in fields.items()])  # type: ignore[attr-defined]

    def event(self) -> dict:
        """The change as a line of events.jsonl (the step is added where it lands)."""
        return self.model_dump(mode="json")


class TeamSize(_Change):
    kind: Literal["team_size"]
    value: int = Field(ge=1, le=MAX_TEAM)

    def after(self, s: Setting) -> Setting:
        return replace(s, n_robots=self.value, offline=tuple(i for i in s.offline if i < self.value))

    def reconfigure(self, cfg) -> dict:
        return {"team_size": self.value}  # the leaving robots' offline marks go with them (Trainer.reconfigure)

    def label(self) -> str:
        return f"team {self.value}"


class LayoutChange(_Change):
    kind: Literal["layout"]
    value: str = Field(min_length=1)

    def check(self, s: Setting) -> None:
        load_layout(self.value, floor=s.floor)  # a UserError naming a layout that does not exist

    def after(self, s: Setting) -> Setting:
        return replace(s, layout=self.value)

    def reconfigure(self, cfg) -> dict:
        return {"layout": self.value}

    def label(self) -> str:
        return f"layout {self.value}"


# comm: CommConfig's own fields (bounds and descriptions), every one optional
_CommFields = create_model(  # type: ignore[call-overload]
    "_CommFields",
    __base__=_Change,
    **{name: (f.annotation, f) for name, f in CommConfig.model_fields.items()},
)


class CommChange(_CommFields):
    kind: Literal["comm"]

    @model_validator(mode="after")
    def _whole(self) -> CommChange:
        if not self.given():
            raise ValueError(f"a comm change names at least one of {', '.join(CommConfig.model_fields)}")
        CommConfig(**self.given())  # the network's own checks (a robot offline twice)
        return self

    def given(self) -> dict:
        return {k: getattr(self, k) for k in CommConfig.model_fields if k in self.model_fields_set}

    def check(self, s: Setting) -> None:
        for i in self.given().get("offline", []):
            s.robot(i)

    def after(self, s: Setting) -> Setting:
        return replace(s, offline=tuple(self.given().get("offline", s.offline)))

    def reconfigure(self, cfg) -> dict:
        return {"comm": {**cfg.comm.model_dump(mode="json"), **self.given()}}

    def label(self) -> str:
        return "comm " + " ".join(f"{k}={v}" for k, v in self.given().items())

    def event(self) -> dict:
        return {"kind": "comm", "changed": list(self.given()), **self.given()}


class Occlusion(_Change):
    kind: Literal["occlusion"]
    value: bool

    def reconfigure(self, cfg) -> dict:
        return {"occlusion": self.value}

    def label(self) -> str:
        return f"occlusion {'on' if self.value else 'off'}"


class Offline(_Change):
    """Robot `robot` goes offline (`kind: offline`) or comes back (`kind: online`)."""

    kind: Literal["offline", "online"]
    robot: int = Field(ge=0)

    def check(self, s: Setting) -> None:
        s.robot(self.robot)

    def _offline(self, now) -> list[int]:
        return sorted(set(now) | {self.robot}) if self.kind == "offline" else sorted(set(now) - {self.robot})

    def after(self, s: Setting) -> Setting:
        return replace(s, offline=tuple(self._offline(s.offline)))

    def reconfigure(self, cfg) -> dict:
        return {"comm": {**cfg.comm.model_dump(mode="json"), "offline": self._offline(cfg.comm.offline)}}

    def label(self) -> str:
        return f"robot {self.robot} {self.kind}"


class Place(_Change):
    """A package or trash at (x, y) in every world (skipped where a robot stands there), or a
    robot: the team grows by one (the worlds are rebuilt) and the new robot starts at (x, y)
    in every world where no other robot is in the way."""

    kind: Literal["place"]
    object: Literal["package", "trash", "robot"]
    x: float
    y: float

    def check(self, s: Setting) -> None:
        if self.object == "robot" and s.n_robots >= MAX_TEAM:
            raise UserError(f"the team already has {MAX_TEAM} robots, the most a world holds")
        clearance = s.robot_clearance if self.object == "robot" else s.item_clearance
        try:
            check_point_on(s.floor_plan(), s.floor, (self.x, self.y), clearance)
        except UserError as exc:
            raise UserError(f"cannot place a {self.object} at ({self.x:g}, {self.y:g}): {exc}") from None

    def after(self, s: Setting) -> Setting:
        return replace(s, n_robots=s.n_robots + 1) if self.object == "robot" else s

    def reconfigure(self, cfg) -> dict:
        return {"team_size": cfg.world.n_robots + 1} if self.object == "robot" else {}

    def edits_worlds(self) -> bool:
        return True

    def edit(self, env):
        if self.object == "robot":
            return env.place_robot_everywhere(env.n_robots - 1, (self.x, self.y))
        return env.place_everywhere(self.object, (self.x, self.y))

    def label(self) -> str:
        return f"place {self.object} ({self.x:g}, {self.y:g})"


class Remove(_Change):
    """The package or trash nearest (x, y) in every world, or robot number `robot` (the
    team shrinks by one, its offline mark goes with it, the worlds are rebuilt)."""

    kind: Literal["remove"]
    object: Literal["package", "trash", "robot"]
    x: float | None = None
    y: float | None = None
    robot: int | None = Field(None, ge=0)

    @model_validator(mode="after")
    def _what(self) -> Remove:
        if self.object == "robot":
            if self.robot is None:
                raise ValueError("removing a robot names it: robot: <its number>")
        elif self.x is None or self.y is None:
            raise ValueError(f"removing a {self.object} names the position to remove the nearest from: x, y")
        return self

    def check(self, s: Setting) -> None:
        if self.object == "robot":
            assert self.robot is not None
            s.robot(self.robot)
            if s.n_robots <= 1:
                raise UserError("the last robot cannot be removed")
            return
        try:
            check_point_on(s.floor_plan(), s.floor, (self.x, self.y), s.item_clearance)
        except UserError as exc:
            raise UserError(f"cannot remove the {self.object} nearest ({self.x:g}, {self.y:g}): {exc}") from None

    def after(self, s: Setting) -> Setting:
        if self.object != "robot":
            return s
        r = self.robot
        return replace(s, n_robots=s.n_robots - 1, offline=tuple(i - (i > r) for i in s.offline if i != r))  # type: ignore[operator]

    def reconfigure(self, cfg) -> dict:
        if self.object != "robot":
            return {}
        assert self.robot is not None
        comm = cfg.comm.without_robot(self.robot)
        return {"team_size": cfg.world.n_robots - 1, "comm": comm.model_dump(mode="json")}

    def edits_worlds(self) -> bool:
        return self.object != "robot"

    def edit(self, env):
        if self.object == "robot":
            return None
        return env.remove_nearest_everywhere(self.object, (self.x, self.y))

    def label(self) -> str:
        if self.object == "robot":
            return f"remove robot {self.robot}"
        return f"remove {self.object} near ({self.x:g}, {self.y:g})"

    def event(self) -> dict:
        return self.model_dump(mode="json", exclude_none=True)


class Respawn(_Change):
    kind: Literal["respawn_items"]

    def edits_worlds(self) -> bool:
        return True

    def edit(self, env):
        return env.respawn_everywhere()

    def label(self) -> str:
        return "respawn all items"


class HelpIdle(_Change):
    """A person's help (issue 30's study): each robot with no package (trash) within its
    sensing reach gets the one farthest from every robot moved to `distance` from it
    (`env/batch_edits.help_idle_everywhere`); the item count stays as it is. A schedule
    repeats it at a rate (`every`)."""

    kind: Literal["help_idle"]
    object: Literal["package", "trash"] = "package"
    distance: float | None = Field(
        None, gt=0, description="how far from the robot (default: a quarter of the sensing square)"
    )

    def check(self, s: Setting) -> None:
        if self.distance is not None and self.distance > s.floor:
            raise UserError(f"help distance {self.distance:g} is more than the floor's side {s.floor:g}")

    def edits_worlds(self) -> bool:
        return True

    def edit(self, env):
        return env.help_idle_everywhere(self.object, self.distance)

    def label(self) -> str:
        return f"help idle robots ({self.object})"

    def event(self) -> dict:
        return self.model_dump(mode="json", exclude_none=True)


Change = Annotated[
    Union[TeamSize, LayoutChange, CommChange, Occlusion, Offline, Place, Remove, Respawn, HelpIdle],
    Field(discriminator="kind"),
]
CHANGE = TypeAdapter(Change)
KINDS = (
    "team_size",
    "layout",
    "comm",
    "occlusion",
    "offline",
    "online",
    "place",
    "remove",
    "respawn_items",
    "help_idle",
)


def parse_change(data: dict):
    """A change from its dict (a schedule entry's `change`, a trainer command); pydantic's
    ValidationError for a bad one (`schedule.py` turns it into a message naming the line)."""
    return CHANGE.validate_python(data)


def describe_event(event: dict) -> str:
    """What a change did, in words (a notification): its label and the worlds that took it."""
    change = change_from_event({k: v for k, v in event.items() if k != "target"})
    text = change.label() if change is not None else str(event.get("kind"))
    landed = Landed.of_event(event)
    return f"{text} {landed.words()}" if landed is not None else text


def change_from_event(event: dict):
    """The change a line of events.jsonl records, or None for an event that changes no
    training world (the mode on screen, pause, the live world's seed, an edit of the
    live world alone)."""
    kind = event.get("kind")
    if kind not in KINDS or event.get("target") == "live":
        return None
    data = {k: v for k, v in event.items() if k not in EVENT_ONLY}
    if kind == "comm":  # the fields that changed (the dashboard writes the whole network)
        changed = data.pop("changed", None) or list(CommConfig.model_fields)
        data = {"kind": "comm", **{k: data[k] for k in changed if k in data}}
    elif kind == "team_size":
        data = {"kind": kind, "value": data["value"]}  # its offline marks follow the rule
    return parse_change(data)
