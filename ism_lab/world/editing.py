"""The dashboard's edits to a running world, between two decisions: put a robot
somewhere, add or remove one, drop an item, remove what is nearest to a click, scatter
the items again. Each edit checks its point and leaves the world ready to step on.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from ism_lab.config import MAX_TEAM
from ism_lab.errors import UserError
from ism_lab.world.items import ItemSlots

if TYPE_CHECKING:
    from ism_lab.layouts import Layout
    from ism_lab.world.batch_world import BatchWorld

KINDS = ("package", "trash", "robot")


def check_point(world: BatchWorld, xy, clearance: float) -> np.ndarray:
    """xy as a point on the floor at least `clearance` from every wall, or a UserError saying why not."""
    return check_point_on(world.layout, world.cfg.floor, xy, clearance)


def check_point_on(layout: Layout, floor: float, xy, clearance: float) -> np.ndarray:
    """`check_point` for a layout and floor without a world (a schedule checked before it runs)."""
    try:
        p = np.asarray(xy, dtype=float).reshape(2)
    except (TypeError, ValueError):
        raise UserError(f"point {xy!r} is not a position (x, y)") from None
    if not np.all(np.isfinite(p)):
        raise UserError(f"point {tuple(p)} is not a finite position")
    h = floor / 2
    if np.any(np.abs(p) > h):
        raise UserError(f"point ({p[0]:.1f}, {p[1]:.1f}) is outside the floor [-{h:g}, {h:g}]^2")
    if not layout.is_free(p[None], clearance)[0]:
        raise UserError(f"point ({p[0]:.1f}, {p[1]:.1f}) is inside or too close to a wall")
    return p


def place_robot(world: BatchWorld, e: int, i: int, xy, heading: float = 0.0) -> None:
    """Put robot i of world e at xy with a heading (radians), at rest."""
    if not 0 <= i < world.n_robots:
        raise UserError(f"no robot {i} (team of {world.n_robots})")
    p = check_point(world, xy, world.robot_radius)
    r = world.robots
    r.pos[e, i] = p
    r.angle[e, i] = heading
    r.vel[e, i] = 0.0
    world.physics.set_poses(r.pos, r.angle, r.vel)


def add_robot(world: BatchWorld, e: int, xy, heading: float = 0.0) -> int:
    """A new robot at xy, at rest, numbered after the others. Returns its index."""
    _single_world(world, "adding a robot")
    if world.n_robots >= MAX_TEAM:
        raise UserError(f"a team has at most {MAX_TEAM} robots")
    p = check_point(world, xy, world.robot_radius)
    r = world.robots
    if np.min(np.linalg.norm(r.pos[e] - p, axis=1)) < 2 * world.robot_radius:
        raise UserError(f"point ({p[0]:.1f}, {p[1]:.1f}) is on top of another robot")
    world.physics.add_robot(e, p, heading)
    i = r.grow()
    r.pos[e, i] = p
    r.angle[e, i] = heading
    return i


def remove_robot(world: BatchWorld, e: int, index: int) -> None:
    """Robot `index` leaves; the ones after it move down one place."""
    _single_world(world, "removing a robot")
    if world.n_robots <= 1:
        raise UserError("the last robot cannot be removed")
    if not 0 <= index < world.n_robots:
        raise UserError(f"no robot {index} (team of {world.n_robots})")
    world.physics.remove_robot(e, index)
    world.robots.drop(index)


def _single_world(world: BatchWorld, what: str) -> None:
    # Every world of a batch has the same team size (the arrays are (E, N)).
    if world.n_envs != 1:
        raise UserError(
            f"{what} needs a single world (this batch has {world.n_envs}); use set_team_size for a whole batch"
        )


def place_item(world: BatchWorld, e: int, kind: str, xy) -> int:
    """A package or trash at xy in world e, on the floor at once. Returns its slot."""
    slots = _slots(world, kind)
    p = check_point(world, xy, world.cfg.item_radius)
    k = slots.free_slot(e)
    slots.pos[e, k] = p
    slots.alive[e, k] = True
    slots.timer[e, k] = 0.0
    return k


def nearest(world: BatchWorld, e: int, xy, kinds=KINDS) -> tuple[str, int] | None:
    """(kind, index) of the object nearest to xy in world e (a robot only if more than
    one is left), None if nothing of those kinds is there."""
    p = np.asarray(xy, dtype=float).reshape(2)
    best = None
    for kind in kinds:
        if kind == "robot":
            if world.n_robots <= 1:
                continue
            cand, ok = world.robots.pos[e], np.ones(world.n_robots, dtype=bool)
        else:
            slots = _slots(world, kind)
            cand, ok = slots.pos[e], slots.active[e]
        if not ok.any():
            continue
        d = np.where(ok, np.linalg.norm(cand - p, axis=1), np.inf)
        j = int(d.argmin())
        if best is None or d[j] < best[0]:
            best = (d[j], kind, j)
    return None if best is None else (best[1], best[2])


def remove_nearest(world: BatchWorld, e: int, xy, kinds=KINDS) -> tuple[str, int] | None:
    """Remove the object nearest to xy in world e (a robot only if more than one is left).
    Returns (kind, index) of what went, None if nothing of those kinds is there."""
    best = nearest(world, e, xy, kinds)
    if best is None:
        return None
    kind, j = best
    if kind == "robot":
        remove_robot(world, e, j)
    else:
        slots = _slots(world, kind)
        slots.alive[e, j] = False
        slots.timer[e, j] = 0.0
    return kind, j


def respawn_items(world: BatchWorld, e: int) -> None:
    """Every item of world e at a new random free point, on the floor at once."""
    for slots in (world.packages, world.trash):
        alive = slots.alive[e]
        slots.pos[e, alive] = world.sample_item_points((int(alive.sum()),))
        slots.timer[e, alive] = 0.0


def _slots(world: BatchWorld, kind: str) -> ItemSlots:
    if kind == "package":
        return world.packages
    if kind == "trash":
        return world.trash
    raise UserError(f"unknown item kind {kind!r}; use 'package' or 'trash'")
