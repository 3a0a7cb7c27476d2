"""Layouts that change with time: the `changes:` section of a layout file, as data.

    changes:
      doors:                      # a wall (or a stretch of one) that closes and opens
        - wall: 2                 #   index into `walls`, 0-based, in file order
          segment: [[-20, 5], [-14, 5]]   # optional: the stretch of that wall that opens
          closed: [[0, 300]]      #   decisions [from, to) during which it is closed
          period: 600             #   optional: the pattern repeats every 600 decisions
      moving_walls:               # a wall that jumps to another place and back
        - wall: 4
          to: [[10, 18], [10, 50]]
          moved: [[1000, 2000]]   #   decisions [from, to) during which it stands at `to`
          period: 3000            #   optional
      density:                    # how many packages and trash the world holds
        steps:                    #   from decision `at` on (a count left out stays as it was)
          - {at: 0, packages: 25, trash: 10}
          - {at: 5000, packages: 10, trash: 20}
        period: 10000             #   optional
      switches:                   # the world becomes another layout from decision `at` on
        - {at: 20000, layout: office}

Time is the world's clock: decisions of the world since it was built (0.1 s of simulated
time each with the default physics), the same in every world of a batch and never reset
by an episode's end. It does not depend on the team size or the number of worlds, which
the training step count (robot decisions summed over robots and worlds) does; a change
written for 4 robots in 64 worlds happens at the same simulated moment with 6 robots in
8. A door open at every decision of [from, to) of no interval is open; the clock value
is the number of decisions taken, so `closed: [[0, 300]]` means the robots' first 300
decisions see the door closed.

`LayoutChanges` is the section resolved against its layout's walls: which pieces of wall
exist at clock t (`walls_at`), the item counts (`density_at`), the layout switched to
(`switch_at`), and the next clock at which any of these can change (`next_change`), so
the world looks at it only then. Every bad reference is refused with the field's name:
a door on a wall that is not there or a stretch that is not on its wall, a moving wall
off the floor or inside another wall, a switch to a layout that does not exist.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Callable

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, field_validator, model_validator

from ism_lab.errors import ConfigError

Point = tuple[float, float]
Segment = tuple[Point, Point]
Interval = tuple[int, int]
MAX_ITEMS = 1000  # as world.n_packages and world.n_trash


def _check_intervals(intervals: list[Interval], period: int | None) -> list[Interval]:
    last = -1
    for a, b in intervals:
        if a < 0 or b <= a:
            raise ValueError(f"[{a}, {b}] is not an interval of decisions [from, to) with 0 <= from < to")
        if a < last:
            raise ValueError(f"[{a}, {b}] starts before the interval ahead of it ends: list them in order, apart")
        if period is not None and b > period:
            raise ValueError(f"[{a}, {b}] reaches past the period ({period}): a pattern lies within one period")
        last = b
    return intervals


class _Timed(BaseModel):
    model_config = ConfigDict(extra="forbid")
    period: int | None = Field(None, gt=0, description="the pattern repeats every `period` decisions")


class DoorSpec(_Timed):
    wall: int = Field(ge=0, description="index of the door's wall in `walls` (0-based)")
    segment: Segment | None = Field(None, description="the stretch of that wall that opens (default: all of it)")
    closed: list[Interval] = Field(min_length=1, description="decisions [from, to) during which the door is closed")

    @model_validator(mode="after")
    def _intervals(self) -> DoorSpec:
        _check_intervals(self.closed, self.period)
        return self


class MovingWallSpec(_Timed):
    wall: int = Field(ge=0, description="index of the wall in `walls` (0-based): where it stands otherwise")
    to: Segment = Field(description="where the wall stands while moved")
    moved: list[Interval] = Field(min_length=1, description="decisions [from, to) during which it stands at `to`")

    @model_validator(mode="after")
    def _intervals(self) -> MovingWallSpec:
        _check_intervals(self.moved, self.period)
        return self


class DensityStep(BaseModel):
    model_config = ConfigDict(extra="forbid")
    at: int = Field(ge=0)
    packages: int | None = Field(None, ge=0, le=MAX_ITEMS)
    trash: int | None = Field(None, ge=0, le=MAX_ITEMS)


class DensitySpec(_Timed):
    steps: list[DensityStep] = Field(min_length=1)

    @model_validator(mode="after")
    def _ordered(self) -> DensitySpec:
        ats = [s.at for s in self.steps]
        if any(b <= a for a, b in zip(ats, ats[1:])):
            raise ValueError(f"steps must come in order of `at`, each later than the one before (got {ats})")
        if self.period is not None and ats[-1] >= self.period:
            raise ValueError(f"a step at {ats[-1]} lies past the period ({self.period})")
        return self


class SwitchSpec(BaseModel):
    model_config = ConfigDict(extra="forbid")
    at: int = Field(gt=0, description="from this decision on, the world is the other layout")
    layout: str = Field(min_length=1, description="a layout's name or the path to its file")


class ChangesSpec(BaseModel):
    model_config = ConfigDict(extra="forbid")
    doors: list[DoorSpec] = []
    moving_walls: list[MovingWallSpec] = []
    density: DensitySpec | None = None
    switches: list[SwitchSpec] = []

    @field_validator("switches")
    @classmethod
    def _switches_ordered(cls, v: list[SwitchSpec]) -> list[SwitchSpec]:
        ats = [s.at for s in v]
        if any(b <= a for a, b in zip(ats, ats[1:])):
            raise ValueError(f"switches must come in order of `at`, each later than the one before (got {ats})")
        return v


# ----------------------------------------------------------------------------- timing


def _phase(t: int, period: int | None) -> int:
    return t % period if period else t


def _inside(intervals: tuple[Interval, ...], period: int | None, t: int) -> bool:
    p = _phase(t, period)
    return any(a <= p < b for a, b in intervals)


def _next_boundary(bounds: tuple[int, ...], period: int | None, t: int) -> int | None:
    """The first clock after t at which a pattern with these boundaries (within a period,
    or absolute) can change."""
    if period is None:
        later = [b for b in bounds if b > t]
        return min(later) if later else None
    base = t - t % period
    return min(b + base + k * period for b in bounds for k in (0, 1) if b + base + k * period > t)


@dataclass(frozen=True)
class _Switch:
    """Something on or off over time: a door closed, a wall moved."""

    intervals: tuple[Interval, ...]
    period: int | None

    def on(self, t: int) -> bool:
        return _inside(self.intervals, self.period, t)

    def next_change(self, t: int) -> int | None:
        return _next_boundary(tuple(x for iv in self.intervals for x in iv), self.period, t)


@dataclass(frozen=True, eq=False)
class LayoutChanges:
    """A layout's changes, resolved against its walls. `pieces` (K, 2, 2) are the
    interior walls with each door's stretch cut out as a piece of its own; `door_of[k]`
    is the door piece k belongs to (-1: none), `mover_of[k]` the moving wall it is
    (-1: none)."""

    pieces: np.ndarray
    door_of: tuple[int, ...]
    mover_of: tuple[int, ...]
    doors: tuple[_Switch, ...]
    movers: tuple[_Switch, ...]
    mover_to: tuple[np.ndarray, ...]
    density: tuple[tuple[int, int | None, int | None], ...]  # (at, packages, trash), in order
    density_period: int | None
    switches: tuple[tuple[int, object], ...]  # (at, the Layout switched to), in order
    states: dict = field(default_factory=dict, repr=False)  # state -> its Layout (layouts.Layout.at)

    def state_at(self, t: int) -> tuple[tuple[bool, ...], tuple[bool, ...]]:
        """(each door closed, each moving wall moved) at clock t."""
        return tuple(d.on(t) for d in self.doors), tuple(m.on(t) for m in self.movers)

    @property
    def door_pieces(self) -> np.ndarray:
        """(D, 2, 2): door d's stretch of wall, in the order of `changes.doors` (the very
        rows `walls_at` puts among the walls while the door is closed)."""
        return self.pieces[[self.door_of.index(d) for d in range(len(self.doors))]].reshape(-1, 2, 2)

    def walls_at(self, state: tuple[tuple[bool, ...], tuple[bool, ...]]) -> np.ndarray:
        """The interior walls (K', 2, 2) of a state: open doors' pieces left out, moved
        walls where they moved to."""
        closed, moved = state
        out = []
        for k, seg in enumerate(self.pieces):
            d, m = self.door_of[k], self.mover_of[k]
            if d >= 0 and not closed[d]:
                continue
            out.append(self.mover_to[m] if m >= 0 and moved[m] else seg)
        return np.array(out, dtype=float).reshape(-1, 2, 2)

    def density_at(self, t: int) -> tuple[int | None, int | None]:
        """(packages, trash) the world holds at clock t; None: the world config's count."""
        p = _phase(t, self.density_period)
        packages: int | None = None
        trash: int | None = None
        for at, n_p, n_t in self.density:
            if at > p:
                break
            packages = n_p if n_p is not None else packages
            trash = n_t if n_t is not None else trash
        return packages, trash

    def switch_at(self, t: int):
        """The layout (a `Layout`) the world has become by clock t, None: still this one."""
        found = None
        for at, layout in self.switches:
            if at <= t:
                found = layout
        return found

    def next_change(self, t: int) -> int | None:
        """The first clock after t at which a door, a wall, the density or the layout can
        change; None: never again."""
        times = [s.next_change(t) for s in (*self.doors, *self.movers)]
        if self.density:
            # with a period, its start is a boundary too: before the first step of each
            # period the world config's counts hold again
            bounds = tuple(at for at, _, _ in self.density) + ((0,) if self.density_period else ())
            times.append(_next_boundary(bounds, self.density_period, t))
        times += [at for at, _ in self.switches if at > t][:1]
        later = [x for x in times if x is not None]
        return min(later) if later else None

    @property
    def most_items(self) -> tuple[int, int]:
        """The largest package and trash counts of the density steps (0 where none)."""
        return max((n for _, n, _ in self.density if n is not None), default=0), max(
            (n for _, _, n in self.density if n is not None), default=0
        )


# ----------------------------------------------------------------------------- resolving


def _dist_point_segment(p: np.ndarray, seg: np.ndarray) -> float:
    a, b = seg
    ab = b - a
    t = float(np.clip(np.dot(p - a, ab) / max(float(np.dot(ab, ab)), 1e-12), 0.0, 1.0))
    return float(np.linalg.norm(p - (a + t * ab)))


def _param_on(seg: np.ndarray, p: np.ndarray) -> float | None:
    """Where p lies along seg (0 at its start, 1 at its end), None if p is off its line."""
    a, b = seg
    ab = b - a
    length2 = float(np.dot(ab, ab))
    t = float(np.dot(p - a, ab)) / length2
    if np.linalg.norm(p - (a + t * ab)) > 1e-6 or not -1e-9 <= t <= 1 + 1e-9:
        return None
    return t


def _fmt(seg) -> str:
    (x1, y1), (x2, y2) = np.asarray(seg, float)
    return f"[[{x1:g}, {y1:g}], [{x2:g}, {y2:g}]]"


def resolve(
    spec: ChangesSpec,
    walls: np.ndarray,
    thickness: float,
    floor: float,
    source: str,
    load: Callable[[str], object],
    overlap: Callable[[np.ndarray, np.ndarray], bool],
) -> LayoutChanges:
    """Check `spec` against the layout's interior walls (W, 2, 2) and resolve it.
    `load(name)` loads a layout switched to; `overlap(s1, s2)` says whether two walls lie
    on one line and share a stretch (the layout's own check)."""
    W = len(walls)

    def wall_of(field: str, i: int) -> np.ndarray:
        if i >= W:
            names = f"walls 0..{W - 1}" if W else "no interior walls"
            raise ConfigError(f"{source}: {field}: there is no wall {i} (the layout has {names})")
        return walls[i]

    pieces: list[np.ndarray] = []
    door_of: list[int] = []
    mover_of: list[int] = []
    cuts: dict[int, list[tuple[float, float, int]]] = {}
    for d, door in enumerate(spec.doors):
        seg = wall_of(f"changes.doors.{d}.wall", door.wall)
        if door.segment is None:
            lo, hi = 0.0, 1.0
        else:
            ts = [_param_on(seg, np.asarray(p, float)) for p in door.segment]
            if ts[0] is None or ts[1] is None or abs(ts[1] - ts[0]) < 1e-9:
                raise ConfigError(
                    f"{source}: changes.doors.{d}.segment {_fmt(door.segment)} is not a stretch of "
                    f"wall {door.wall} {_fmt(seg)}"
                )
            lo, hi = sorted((ts[0], ts[1]))
        for lo2, hi2, d2 in cuts.get(door.wall, []):
            if min(hi, hi2) - max(lo, lo2) > 1e-9:
                raise ConfigError(
                    f"{source}: changes.doors.{d} and changes.doors.{d2} share a stretch of wall {door.wall}"
                )
        cuts.setdefault(door.wall, []).append((lo, hi, d))
    movers: dict[int, int] = {}
    h = floor / 2
    for m, mv in enumerate(spec.moving_walls):
        field = f"changes.moving_walls.{m}"
        wall_of(f"{field}.wall", mv.wall)
        if mv.wall in cuts:
            raise ConfigError(
                f"{source}: {field}.wall: wall {mv.wall} is a door's; a wall is a door or moves, not both"
            )
        if mv.wall in movers:
            raise ConfigError(
                f"{source}: {field}.wall: wall {mv.wall} already moves (changes.moving_walls.{movers[mv.wall]})"
            )
        to = np.asarray(mv.to, float)
        if np.any(np.abs(to) > h + 1e-9):
            raise ConfigError(
                f"{source}: {field}.to {_fmt(to)} lies off the floor (coordinates within [-{h:g}, {h:g}])"
            )
        if np.linalg.norm(to[1] - to[0]) < 1e-6:
            raise ConfigError(f"{source}: {field}.to {_fmt(to)} has zero length")
        for j in range(W):
            if j == mv.wall:
                continue
            inside = all(_dist_point_segment(p, walls[j]) < thickness / 2 for p in to)
            if inside or overlap(to, walls[j]):
                raise ConfigError(f"{source}: {field}.to {_fmt(to)} lies inside wall {j} {_fmt(walls[j])}")
        movers[mv.wall] = m

    for i in range(W):
        seg = walls[i]
        a, b = seg
        if i in movers:
            pieces.append(seg)
            door_of.append(-1)
            mover_of.append(movers[i])
            continue
        t = 0.0
        for lo, hi, d in sorted(cuts.get(i, [])):
            if lo - t > 1e-9:
                pieces.append(np.array([a + t * (b - a), a + lo * (b - a)]))
                door_of.append(-1)
                mover_of.append(-1)
            pieces.append(np.array([a + lo * (b - a), a + hi * (b - a)]))
            door_of.append(d)
            mover_of.append(-1)
            t = hi
        if 1.0 - t > 1e-9:
            pieces.append(np.array([a + t * (b - a), b]))
            door_of.append(-1)
            mover_of.append(-1)

    switches = []
    for s, sw in enumerate(spec.switches):
        try:
            target = load(sw.layout)
        except ConfigError as exc:
            raise ConfigError(f"{source}: changes.switches.{s}.layout: {exc}") from None
        if getattr(target, "changes", None) is not None and target.changes.switches:  # type: ignore[attr-defined]
            raise ConfigError(
                f"{source}: changes.switches.{s}.layout: {sw.layout!r} switches layouts itself; list every "
                "switch in one layout instead"
            )
        switches.append((sw.at, target))

    density = spec.density
    return LayoutChanges(
        pieces=np.array(pieces, dtype=float).reshape(-1, 2, 2),
        door_of=tuple(door_of),
        mover_of=tuple(mover_of),
        doors=tuple(_Switch(tuple(map(tuple, d.closed)), d.period) for d in spec.doors),  # type: ignore[arg-type]
        movers=tuple(_Switch(tuple(map(tuple, m.moved)), m.period) for m in spec.moving_walls),  # type: ignore[arg-type]
        mover_to=tuple(np.asarray(m.to, float) for m in spec.moving_walls),
        density=tuple((s.at, s.packages, s.trash) for s in density.steps) if density else (),
        density_period=density.period if density else None,
        switches=tuple(switches),
    )
