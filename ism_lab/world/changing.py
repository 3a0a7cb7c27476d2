"""A world whose layout changes with its clock (`layouts/changes.py`): doors that close
and open, walls that move, item counts that change, a switch to another layout.

The world's clock counts its decisions since it was built. A change written for clock c
lands between decisions: after decision c's step (and the last observation of any
episode that ended with it), before the robots look for decision c+1, so everything they
sense, every matrix and every line of sight from then on sees it. `BatchWorld` asks only
when the clock reaches `next_change`, so a layout that never changes costs nothing.

What a change does to what stands in its way (a researcher would push, not delete):
- a wall that appears (a door closing, a wall arriving) over a robot moves the robot to
  the nearest point where it fits, at rest; over an item, the item to the nearest free
  point. Nothing else moves.
- fewer items: the highest-numbered slots go; more: free slots come back at random free
  points (from the slots' own streams in the arena, so floors stay alike).
- a switch to another layout ends every episode at that decision (`switch_now`: the
  caller sees done, keeps the final observation, then re-places the robots in the new
  layout) and scatters the items over it, as a layout chosen by hand does.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from ism_lab.layouts import Layout
from ism_lab.layouts.changes import LayoutChanges
from ism_lab.world.items import ItemSlots

# the BatchWorld these functions drive (batch_world.py imports this module, so it is not
# imported back, not even for the type checker: tests/test_layers.py counts that a cycle)
BatchWorld = Any


def layout_at(base: Layout, t: int) -> Layout:
    """The layout a world built on `base` stands in at clock t."""
    if base.changes is None:
        return base
    target = base.changes.switch_at(t)
    return (target if isinstance(target, Layout) else base).at(t)


def next_change(base: Layout, t: int) -> int | None:
    """The first clock after t at which the world on `base` may change (None: never)."""
    if base.changes is None:
        return None
    times = [base.changes.next_change(t)]
    current = layout_at(base, t)
    if current.changes is not None and current.changes is not base.changes:
        times.append(current.changes.next_change(t))
    later = [x for x in times if x is not None]
    return min(later) if later else None


def switch_now(base: Layout, t: int) -> bool:
    """Whether a layout switch lands at clock t (it ends every episode)."""
    return base.changes is not None and any(at == t for at, _ in base.changes.switches)


def most_items(base: Layout) -> tuple[int, int]:
    """The most packages and trash any density step of `base` (or a layout it switches
    to) asks for: the slots are made that many from the start, so that no array a hub
    keeps per slot changes size mid-run."""
    sets: list[LayoutChanges] = []
    if base.changes is not None:
        sets.append(base.changes)
        sets += [t.changes for _, t in base.changes.switches if isinstance(t, Layout) and t.changes is not None]
    most = [c.most_items for c in sets]
    return max((p for p, _ in most), default=0), max((t for _, t in most), default=0)


def follow_clock(world: BatchWorld) -> bool:
    """Bring the world to what its layout says at its clock. Returns whether the walls
    changed (the caller's sensors, which read the walls, then look again)."""
    t = world.clock
    base = world.base_layout
    new = layout_at(base, t)
    changed = new is not world.layout
    if changed:
        old = world.layout
        world.install_walls(new)
        if new.source != old.source:  # a switch: a new floor plan, new items (the robots: caller's reset)
            for slots in (world.packages, world.trash):
                slots.pos[:] = world.sample_item_points(slots.pos.shape[:2])
                slots.timer[:] = 0
        else:
            fresh = _new_walls(old.interior, new.interior)
            if len(fresh):
                _settle_robots(world, fresh)
                _settle_items(world, fresh)
    density = density_at(new, t)
    if density != world.density:  # only a step of the density changes the counts (edits stay)
        set_density(world, *density)
    world.next_change = next_change(base, t)
    return changed


def density_at(layout: Layout, t: int) -> tuple[int | None, int | None]:
    return layout.changes.density_at(t) if layout.changes is not None else (None, None)


def _new_walls(old: np.ndarray, new: np.ndarray) -> np.ndarray:
    """The segments of `new` (K, 2, 2) that `old` does not have."""
    old_rows = {seg.tobytes() for seg in np.asarray(old, float).reshape(-1, 2, 2)}
    return np.array([s for s in np.asarray(new, float).reshape(-1, 2, 2) if s.tobytes() not in old_rows]).reshape(
        -1, 2, 2
    )


def _near_segments(points: np.ndarray, segs: np.ndarray, reach: float) -> np.ndarray:
    """(M,) bool: the points (M, 2) within `reach` of any segment (K, 2, 2)."""
    near = np.zeros(len(points), dtype=bool)
    for (ax, ay), (bx, by) in segs:
        abx, aby = bx - ax, by - ay
        u = np.clip(((points[:, 0] - ax) * abx + (points[:, 1] - ay) * aby) / max(abx * abx + aby * aby, 1e-12), 0, 1)
        near |= np.hypot(points[:, 0] - ax - u * abx, points[:, 1] - ay - u * aby) < reach
    return near


def _nearest(points: np.ndarray, cells: np.ndarray) -> np.ndarray:
    """The nearest of `cells` (C, 2) to each point (M, 2)."""
    out = np.empty_like(points)
    for i, p in enumerate(points):
        out[i] = cells[int(np.argmin(((cells - p) ** 2).sum(axis=1)))]
    return out


def _settle_robots(world: BatchWorld, fresh: np.ndarray) -> None:
    r = world.robots
    flat = r.pos.reshape(-1, 2)
    hit = _near_segments(flat, fresh, world.robot_radius + world.layout.thickness / 2)
    if not hit.any():
        return
    e, n = np.unravel_index(np.flatnonzero(hit), r.pos.shape[:2])
    r.pos[e, n] = _nearest(flat[hit], world.robot_cells)
    r.vel[e, n] = 0.0
    world.physics.set_poses(r.pos, r.angle, r.vel)


def _settle_items(world: BatchWorld, fresh: np.ndarray) -> None:
    reach = world.cfg.item_radius + world.layout.thickness / 2
    for slots in (world.packages, world.trash):
        flat = slots.pos.reshape(-1, 2)
        hit = _near_segments(flat, fresh, reach) & slots.alive.reshape(-1)
        if hit.any():
            e, k = np.unravel_index(np.flatnonzero(hit), slots.alive.shape)
            slots.pos[e, k] = _nearest(flat[hit], world.item_cells)


def set_density(world: BatchWorld, packages: int | None, trash: int | None) -> None:
    """Every world holds `packages` and `trash` items (None: the world config's count)."""
    world.density = (packages, trash)
    cfg = world.cfg
    _set_count(world, world.packages, cfg.n_packages if packages is None else packages)
    _set_count(world, world.trash, cfg.n_trash if trash is None else trash)


def _set_count(world: BatchWorld, slots: ItemSlots, n: int) -> None:
    if bool((slots.alive.sum(axis=1) == n).all()):
        return
    if slots.pos.shape[1] < n:
        slots.grow(n - slots.pos.shape[1])
    gone = slots.alive & (np.cumsum(slots.alive, axis=1) > n)
    slots.alive[gone] = False
    slots.timer[gone] = 0.0
    need = n - slots.alive.sum(axis=1)
    back = ~slots.alive & (np.cumsum(~slots.alive, axis=1) <= need[:, None])
    if back.any():
        slots.pos[back] = world.respawn_points(slots, back)
        slots.alive[back] = True
        slots.timer[back] = 0.0
