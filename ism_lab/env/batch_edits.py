"""Edits that land in every world of a batch at once: the interventions a person (the
dashboard's World tab) or a schedule makes in the training worlds, where
`world/editing.py` edits one world at a time.

A placement lands at the same floor position in every world. The worlds of a batch share
one layout, so a position off the floor or inside (or too close to) a wall is refused
for all of them, with a message naming it, before any world changes. Where the position
is free of walls but taken in some worlds (a robot stands there), those worlds are
skipped and the others take it: `Landed` says how many took it and how many were
skipped. Removing the nearest package or trash removes, in each world, the one of that
kind nearest the position; a world that has none left is skipped.

Each function takes a `BatchEnv` (`env`; not imported here: batch.py imports this) and
changes its worlds between two decisions; the caller observes again
(`BatchEnv.observe()`) before the next decision, as after any live edit.
"""

from __future__ import annotations

from dataclasses import dataclass
import numpy as np

from ism_lab.errors import UserError
from ism_lab.world import editing

ITEMS = ("package", "trash")


@dataclass(frozen=True)
class Landed:
    """How an edit went over a batch: the worlds it landed in and those it skipped."""

    worlds: int
    skipped: int = 0
    why: str = ""  # what the skipped worlds had (a robot on the spot, nothing to remove)

    def words(self) -> str:
        if not self.skipped:
            return f"in all {self.worlds} worlds"
        return f"in {self.worlds} of {self.worlds + self.skipped} worlds ({self.skipped} skipped: {self.why})"

    def as_event(self) -> dict:
        return {"worlds": self.worlds, "skipped": self.skipped, **({"why": self.why} if self.skipped else {})}

    @classmethod
    def of_event(cls, event: dict) -> Landed | None:
        if "worlds" not in event:
            return None
        return cls(int(event["worlds"]), int(event.get("skipped", 0)), str(event.get("why", "")))


def clearance(env, kind: str) -> float:
    """How far from every wall a thing of `kind` must be."""
    if kind == "robot":
        return env.world.robot_radius
    if kind in ITEMS:
        return env.world_cfg.item_radius
    raise UserError(f"unknown object {kind!r}; use package, trash or robot")


def check_position(env, kind: str, xy) -> np.ndarray:
    """The position as a point every world of the batch can hold a `kind` at (walls and
    floor are the same in all of them), or a UserError naming it."""
    return editing.check_point(env.world, xy, clearance(env, kind))


def _robot_on(env, p: np.ndarray, gap: float, skip: int | None = None) -> np.ndarray:
    """(E,) whether a robot (other than robot `skip`) stands within `gap` of p in each world."""
    d = np.linalg.norm(env.world.robots.pos - p, axis=2)  # (E, N)
    if skip is not None:
        d[:, skip] = np.inf
    return (d < gap).any(axis=1)


def place_item_everywhere(env, kind: str, xy) -> Landed:
    """A package or trash at xy in every world where no robot stands on that spot."""
    if kind not in ITEMS:
        raise UserError(f"unknown item {kind!r}; use package or trash")
    p = check_position(env, kind, xy)
    taken = _robot_on(env, p, env.world.robot_radius + env.world_cfg.item_radius)
    for e in np.flatnonzero(~taken):
        editing.place_item(env.world, int(e), kind, p)
    return Landed(int((~taken).sum()), int(taken.sum()), "a robot stood there")


def place_robot_everywhere(env, index: int, xy) -> Landed:
    """Robot `index` moved to xy, at rest, in every world where no other robot is in the way
    (where one is, it stays where it was)."""
    w = env.world
    if not 0 <= index < w.n_robots:
        raise UserError(f"no robot {index} (team of {w.n_robots})")
    p = check_position(env, "robot", xy)
    taken = _robot_on(env, p, 2 * w.robot_radius, skip=index)
    r = w.robots
    r.pos[~taken, index] = p
    r.angle[~taken, index] = 0.0
    r.vel[~taken, index] = 0.0
    w.physics.set_poses(r.pos, r.angle, r.vel)  # one teleport for the whole batch
    return Landed(int((~taken).sum()), int(taken.sum()), "another robot stood there")


def remove_nearest_everywhere(env, kind: str, xy) -> Landed:
    """In every world, the package (or trash) nearest xy goes; a world with none is skipped."""
    if kind not in ITEMS:
        raise UserError(f"unknown item {kind!r}; use package or trash (a robot leaves the team by its number)")
    p = check_position(env, kind, xy)
    done = 0
    for e in range(env.n_envs):
        if editing.remove_nearest(env.world, e, p, kinds=(kind,)) is not None:
            done += 1
    return Landed(done, env.n_envs - done, f"no {kind} left")


def respawn_everywhere(env) -> Landed:
    """Every item of every world at a new random free point."""
    for e in range(env.n_envs):
        editing.respawn_items(env.world, e)
    return Landed(env.n_envs)


def help_idle_everywhere(env, kind: str = "package", distance: float | None = None) -> Landed:
    """A person's help: in every world, each robot that has no `kind` within its sensing
    reach (half the sensing square's side) gets the item of that kind farthest from every
    robot moved to a free point `distance` away from it (default a quarter of the sensing
    square: in sight), at a random bearing. The item count stays the same; a world with
    no idle robot, or no item to move, is skipped. Random bearings come from the world's
    own generator, so a seed gives the same help."""
    if kind not in ITEMS:
        raise UserError(f"unknown item {kind!r}; use package or trash")
    w = env.world
    reach = env.world_cfg.sensing.size / 2
    distance = reach / 2 if distance is None else float(distance)
    if not 0 < distance <= env.world_cfg.floor:
        raise UserError(f"help distance must be above 0 and at most the floor's side, got {distance:g}")
    slots = w.packages if kind == "package" else w.trash
    gap = clearance(env, kind)
    helped = 0
    for e in range(env.n_envs):
        moved = False
        for i in range(w.n_robots):
            robots = w.robots.pos[e]
            active = slots.active[e]
            if not active.any():
                break
            d = np.linalg.norm(slots.pos[e][:, None, :] - robots[None, :, :], axis=2)  # (K, N)
            if (d[active, i] < reach).any():
                continue  # this robot has one in reach
            far = np.where(active, d.min(axis=1), -np.inf)
            k = int(far.argmax())
            bearings = w.rng.uniform(-np.pi, np.pi, size=16)
            points = robots[i] + distance * np.stack([np.cos(bearings), np.sin(bearings)], axis=1)
            h = env.world_cfg.floor / 2 - gap
            ok = np.all(np.abs(points) <= h, axis=1) & w.layout.is_free(points, gap)
            ok &= np.linalg.norm(points[:, None, :] - robots[None, :, :], axis=2).min(axis=1) > w.robot_radius + gap
            if not ok.any():
                continue  # walls all round at that distance
            slots.pos[e, k] = points[int(np.flatnonzero(ok)[0])]
            slots.timer[e, k] = 0.0
            moved = True
        helped += moved
    return Landed(helped, env.n_envs - helped, f"no robot without a {kind} in reach")
