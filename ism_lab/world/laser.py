"""The laser: a beam of length L and radius r from each firing robot's front along its
heading (SPEC section 3). The first thing it meets decides: a trash is cleaned, a robot
is hit, a wall stops it. Vectorised over all worlds and robots."""

from __future__ import annotations

import numpy as np

NOTHING, TRASH, ROBOT, WALL = 0, 1, 2, 3


def _circle_hits(origin, direction, centres, radius, length):
    """Distance along each beam to where it first meets each circle, inf if it misses.
    origin, direction (M, 2); centres (M, K, 2) -> (M, K)."""
    rel = centres - origin[:, None, :]
    along = rel[..., 0] * direction[:, None, 0] + rel[..., 1] * direction[:, None, 1]
    perp = rel[..., 0] * direction[:, None, 1] - rel[..., 1] * direction[:, None, 0]
    reach = radius * radius - perp * perp
    entry = along - np.sqrt(np.maximum(reach, 0.0))
    hit = (reach > 0) & (along > -radius) & (entry <= length)
    return np.where(hit, np.maximum(entry, 0.0), np.inf)


def _wall_hits(origin, direction, walls, length):
    """Distance along each beam's centre line to the nearest wall segment, inf if none.
    origin, direction (M, 2); walls (W, 2, 2) shared by all worlds -> (M,)."""
    a = walls[:, 0, :]
    s = walls[:, 1, :] - a
    ox, oy = origin[:, 0, None], origin[:, 1, None]
    dx, dy = direction[:, 0, None], direction[:, 1, None]
    denom = dx * s[:, 1] - dy * s[:, 0]
    qx, qy = a[:, 0] - ox, a[:, 1] - oy
    with np.errstate(divide="ignore", invalid="ignore"):
        t = (qx * s[:, 1] - qy * s[:, 0]) / denom   # along the beam
        u = (qx * dy - qy * dx) / denom             # along the wall, 0..1 on the segment
    ok = (np.abs(denom) > 1e-12) & (t >= 0) & (t <= length) & (u >= 0) & (u <= 1)
    return np.where(ok, t, np.inf).min(axis=-1, initial=np.inf)


def fire(origin: np.ndarray, direction: np.ndarray, firing: np.ndarray, robots: np.ndarray,
         robot_radius: float, trash: np.ndarray, trash_active: np.ndarray, item_radius: float,
         walls: np.ndarray, length: float, beam_radius: float):
    """Cast the beam of every firing robot (only those: most robots hold fire most of the
    time). Returns (kind (E, N) of NOTHING/TRASH/ROBOT/WALL, target index (E, N),
    distance along the beam to what stopped it (E, N), `length` if nothing did)."""
    E, N = firing.shape
    kind = np.full((E, N), NOTHING, dtype=np.int8)
    target = np.full((E, N), -1, dtype=np.int64)
    dist = np.full((E, N), np.inf)
    e, i = np.nonzero(firing)
    if len(e) == 0:
        return kind, target, dist
    o, d = origin[e, i], direction[e, i]
    d_trash = _circle_hits(o, d, trash[e], item_radius + beam_radius, length)
    d_trash = np.where(trash_active[e], d_trash, np.inf)
    d_robot = _circle_hits(o, d, robots[e], robot_radius + beam_radius, length)
    d_robot[np.arange(len(e)), i] = np.inf  # a robot never shoots itself
    d_wall = _wall_hits(o, d, walls, length)

    t_best = d_trash.min(axis=-1, initial=np.inf)
    r_best = d_robot.min(axis=-1, initial=np.inf)
    first = np.minimum(np.minimum(t_best, r_best), d_wall)
    is_trash = np.isfinite(t_best) & (t_best <= first)
    is_robot = ~is_trash & np.isfinite(r_best) & (r_best <= first)
    is_wall = ~is_trash & ~is_robot & np.isfinite(d_wall)
    k = np.full(len(e), NOTHING, dtype=np.int8)
    k[is_trash], k[is_robot], k[is_wall] = TRASH, ROBOT, WALL
    tgt = np.full(len(e), -1, dtype=np.int64)
    if d_trash.shape[-1]:
        tgt[is_trash] = d_trash.argmin(axis=-1)[is_trash]
    tgt[is_robot] = d_robot.argmin(axis=-1)[is_robot]
    kind[e, i], target[e, i], dist[e, i] = k, tgt, np.minimum(first, length)
    return kind, target, dist
