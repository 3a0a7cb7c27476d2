"""The Network tab's settings: how ISM-Shared's uploads and broadcasts travel (`comm`,
see `ism_lab/hub.py`), parsed and checked as a whole (`comm_update` raises `UserError`
naming the bad value), and described in words. The parsers are lenient where a browser
sends every keystroke ("1," on the way to "1, 3"), strict about everything else. The
tab's handlers: network_actions.py.
"""

from __future__ import annotations

import re

from ism_lab.config import CommConfig
from ism_lab.dashboard.inputs import number as _number
from ism_lab.dashboard.inputs import whole
from ism_lab.errors import UserError

COMM_FIELDS = ("drop", "delay", "broadcast_drop", "max_age", "offline")
MAX_DELAY = 1000  # CommConfig's bound


# ----------------------------------------------------------------------------- parsing


def probability(label: str, value) -> float:
    v = _number(value)
    if v is None or not 0.0 <= v <= 1.0:
        raise UserError(f"{label} must be a probability from 0 to 1, got {value!r}")
    return v


def delay(value) -> int:
    return whole("delay", value, 0, MAX_DELAY, noun="a whole number of decisions")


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
            raise UserError(f'offline robots are robot numbers 0, 1, 2, ... such as "1, 3"; got {value!r}')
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
    parse = {
        "drop": lambda v: probability("upload drop", v),
        "delay": delay,
        "broadcast_drop": lambda v: probability("broadcast drop", v),
        "max_age": max_age,
        "offline": offline,
    }
    for key, value in changes.items():
        new[key] = parse[key](value)
    n = min(team, live)
    missing = [i for i in new["offline"] if i >= n]
    if missing:
        which = "the team" if team <= live else "the live world"
        raise UserError(f"robot {missing[0]} does not exist: {which} has {n} robots (0..{n - 1})")
    return CommConfig(**new)


def offline_after_team(comm: CommConfig, n: int) -> tuple[CommConfig, list[int]]:
    """The network for a team of n and the offline marks that left with their robots
    (`CommConfig.for_team`, the one rule the trainer follows too)."""
    return comm.for_team(n)


def describe_comm(comm: dict) -> str:
    """One line for the Network tab and the export."""
    c = CommConfig(**comm)
    if c.perfect:
        return "perfect (every upload arrives at once and every robot gets the matrix: the paper's ISM-Shared" + (
            f"; max age {c.max_age} has no effect without losses)" if c.max_age is not None else ")"
        )
    parts = [
        f"upload drop {c.drop * 100:g}%",
        f"delay {c.delay} decision{'s' if c.delay != 1 else ''}",
        f"broadcast drop {c.broadcast_drop * 100:g}%",
        "never forgets" if c.max_age is None else f"forgets after {c.max_age} decisions",
        f"offline robots {format_offline(c.offline)}" if c.offline else "no robot offline",
    ]
    return ", ".join(parts)
