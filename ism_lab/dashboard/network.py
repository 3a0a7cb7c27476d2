"""The Network tab's commands: how ISM-Shared's uploads and broadcasts travel (`comm`,
see `ism_lab/hub.py`) and whether walls block the view (`world.sensing.occlusion`).

Mixed into `Dashboard` like `actions.py`. Each handler checks the whole new setting
first (`comm_update` raises `UserError` naming the bad value) and only then changes the
live world, the state, every trainer and events.jsonl, so a refusal leaves all of them
as they were. The parsers are lenient where a browser sends every keystroke ("1," on
the way to "1, 3"), strict about everything else.
"""

from __future__ import annotations

import re
from typing import TYPE_CHECKING, Callable

import numpy as np

from ism_lab.config import MODES, CommConfig
from ism_lab.dashboard.history import finite_number
from ism_lab.dashboard.trainer_messages import TrainerCommand
from ism_lab.errors import UserError

if TYPE_CHECKING:
    from ism_lab.dashboard.live_world import LiveWorld
    from ism_lab.dashboard.scene import Geometry
    from ism_lab.dashboard.state import LiveState
    from ism_lab.dashboard.trainers import TrainerPool

COMM_FIELDS = ("drop", "delay", "broadcast_drop", "max_age", "offline")
MAX_DELAY = 1000  # CommConfig's bound


# ----------------------------------------------------------------------------- parsing

def _number(value) -> float | None:
    # a GUI's true/false is not a number here, though float() would take it
    return None if isinstance(value, bool) else finite_number(value)


def probability(label: str, value) -> float:
    v = _number(value)
    if v is None or not 0.0 <= v <= 1.0:
        raise UserError(f"{label} must be a probability from 0 to 1, got {value!r}")
    return v


def delay(value) -> int:
    v = _number(value)
    if v is None or v != int(v) or not 0 <= v <= MAX_DELAY:
        raise UserError(f"delay must be a whole number of decisions from 0 to {MAX_DELAY}, got {value!r}")
    return int(v)


def max_age(value) -> int | None:
    """None, "" or "never": the hub never forgets; else a whole number of decisions >= 0."""
    if value is None or (isinstance(value, str) and value.strip().lower() in ("", "never", "none")):
        return None
    v = _number(value.strip() if isinstance(value, str) else value)
    if v is None or v != int(v) or v < 0:
        raise UserError(f"max age must be a whole number of decisions >= 0, or empty for never; got {value!r}")
    return int(v)


def offline(value) -> list[int]:
    """Robot numbers, from a list or a text such as "1, 3" (commas or spaces; repeats and
    a trailing comma are fine, so typing "1, 3" key by key never fails halfway)."""
    if isinstance(value, str):
        items = re.split(r"[,\s;]+", value.strip())
    elif isinstance(value, (list, tuple)):
        items = list(value)
    else:
        items = [] if value is None else [value]
    out = set()
    for item in items:
        if isinstance(item, str) and not item:
            continue
        v = _number(item)
        if v is None or v != int(v) or v < 0:
            raise UserError(f"offline robots are robot numbers 0, 1, 2, ... such as \"1, 3\"; got {value!r}")
        out.add(int(v))
    return sorted(out)


def format_offline(robots: list[int]) -> str:
    return ", ".join(str(i) for i in robots)


def format_max_age(age: int | None) -> str:
    return "" if age is None else str(age)


def comm_update(current: CommConfig, changes: dict, team: int, live: int) -> CommConfig:
    """`current` with `changes` applied, checked as a whole. `team`: the training team's
    size; `live`: the live world's (it can differ after robots were placed or removed
    by clicks). An offline robot must exist in both."""
    unknown = sorted(set(changes) - set(COMM_FIELDS))
    if unknown:
        raise UserError(f"unknown network setting {unknown[0]!r}; use one of {', '.join(COMM_FIELDS)}")
    new = current.model_dump()
    parse = {"drop": lambda v: probability("upload drop", v), "delay": delay,
             "broadcast_drop": lambda v: probability("broadcast drop", v), "max_age": max_age, "offline": offline}
    for key, value in changes.items():
        new[key] = parse[key](value)
    n = min(team, live)
    missing = [i for i in new["offline"] if i >= n]
    if missing:
        which = "the team" if team <= live else "the live world"
        raise UserError(f"robot {missing[0]} does not exist: {which} has {n} robots (0..{n - 1})")
    return CommConfig(**new)


def offline_after_team(comm: CommConfig, n: int) -> tuple[CommConfig, list[int]]:
    """The rule for a team that shrinks below an offline robot: the robots that leave
    take their offline marks with them (a mark for a robot that is not there means
    nothing). Returns the network for the new team and the marks that went."""
    left = [i for i in comm.offline if i >= n]
    if not left:
        return comm, []
    return comm.model_copy(update={"offline": [i for i in comm.offline if i < n]}), left


def describe_comm(comm: dict) -> str:
    """One line for the Network tab and the export."""
    c = CommConfig(**comm)
    if c.perfect:
        return ("perfect (every upload arrives at once and every robot gets the matrix: the paper's ISM-Shared"
                + (f"; max age {c.max_age} has no effect without losses)" if c.max_age is not None else ")"))
    parts = [f"upload drop {c.drop * 100:g}%", f"delay {c.delay} decision{'s' if c.delay != 1 else ''}",
             f"broadcast drop {c.broadcast_drop * 100:g}%",
             "never forgets" if c.max_age is None else f"forgets after {c.max_age} decisions",
             f"offline robots {format_offline(c.offline)}" if c.offline else "no robot offline"]
    return ", ".join(parts)


# ----------------------------------------------------------------------------- commands

class NetworkActions:
    """Its public methods are exactly the Network tab's command handlers (in the command
    table, see command_table.py); they run on the loop thread only."""

    # What the handlers use, all set by `Dashboard.__init__` (server.py):
    state: LiveState  # what the user set, the network and occlusion included
    live: LiveWorld  # the world on screen
    trainers: TrainerPool  # each mode's trainer process
    geom: Geometry  # the robots' size, for the offline tool's click
    notify: Callable[..., None]  # the Dashboard's message to a browser

    def _comm(self) -> CommConfig:
        return CommConfig(**self.state.comm)

    def _apply_comm(self, new: CommConfig, **event) -> None:
        """Put a checked network into the live world, the state, every trainer and the
        run folders. The live world's `set_comm` validates again; it cannot refuse a
        setting `comm_update` let through, so nothing after it is left undone."""
        old = self.state.comm
        self.live.set_comm(new)
        self.state.comm = new.model_dump(mode="json")
        self.trainers.broadcast(TrainerCommand.CONFIGURE, comm=self.state.comm)
        changed = [k for k in COMM_FIELDS if old[k] != self.state.comm[k]]
        self.trainers.record_event(MODES, kind="comm", changed=changed, **self.state.comm, **event)

    def change_comm(self, client, **changes) -> None:
        new = comm_update(self._comm(), changes, self.state.team_size, self.live.n_robots)
        if new != self._comm():
            self._apply_comm(new)

    def perfect_network(self, client) -> None:
        if self._comm() != CommConfig():
            self._apply_comm(CommConfig())

    def set_occlusion(self, client, value) -> None:
        if not isinstance(value, (bool, np.bool_)):
            raise UserError(f"walls block the view: expected on or off (true or false), got {value!r}")
        on = bool(value)
        if on == self.state.occlusion:
            return
        self.live.set_occlusion(on)
        self.state.occlusion = on
        self.trainers.broadcast(TrainerCommand.CONFIGURE, occlusion=on)
        self.trainers.record_event(MODES, kind="occlusion", value=on)

    def _toggle_offline(self, client, xy) -> None:
        """The click tool: the robot nearest the click goes offline, or back online."""
        robots = self.live.snapshot()["robots"]
        dist = np.linalg.norm(robots - np.asarray(xy, float), axis=1)
        j = int(dist.argmin())
        if dist[j] > 2 * self.geom.robot_size:
            raise UserError(f"no robot at ({xy[0]:.1f}, {xy[1]:.1f}): click on a robot to take it offline "
                            "or bring it back")
        now = set(self.state.comm["offline"])
        self.change_comm(client, offline=sorted(now ^ {j}))
        self.notify(client, f"robot {j} is {'offline' if j not in now else 'online again'}")

    def _follow_live_comm(self, reason: str) -> None:
        """A robot left the live world: its offline marks moved with the robots (see
        `BatchEnv.remove_robot`); the state and the trainers follow the live world."""
        live = self.live.env.comm.model_dump(mode="json")
        if live != self.state.comm:
            self._apply_comm(CommConfig(**live), reason=reason)
