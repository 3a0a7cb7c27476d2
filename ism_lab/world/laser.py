"""The laser: a sphere of radius r (2) cast a distance L (25) from each firing robot's
front along its heading, as FoodCollector's `Physics.SphereCast` (SPEC section 3). The
first thing the sphere meets decides: a trash is cleaned, a robot is hit, a wall stops
it. Vectorised over all worlds and robots."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

NOTHING, TRASH, ROBOT, WALL = 0, 1, 2, 3


def _circle_hits(origin, direction, centres, radius, length):
    """Distance the beam's sphere travels before it first meets each circle (radius = the
    circle's + the beam's), inf if it misses. A circle the sphere already overlaps where
    the beam starts is hit at distance 0 if it lies ahead of the origin, never if behind.
    origin, direction (M, 2); centres (M, K, 2) -> (M, K)."""
    rel = centres - origin[:, None, :]
    along = rel[..., 0] * direction[:, None, 0] + rel[..., 1] * direction[:, None, 1]
    perp = rel[..., 0] * direction[:, None, 1] - rel[..., 1] * direction[:, None, 0]
    reach = radius * radius - perp * perp
    entry = along - np.sqrt(np.maximum(reach, 0.0))
    hit = (reach > 0) & (entry <= length) & ((entry >= 0) | (along >= 0))
    return np.where(hit, np.maximum(entry, 0.0), np.inf)


def _capsule_entry(ox, oy, dx, dy, walls, radius):
    """Distance along each ray to where it first comes within `radius` of each wall's
    centre segment (0 if it starts that close), inf if never. Rays from (ox, oy) along
    the unit (dx, dy), each (M, 1); walls (W, 2, 2) -> (M, W). With rays (K,) and
    walls (K, 2, 2): ray k against wall k -> (K,)."""
    ax, ay = walls[:, 0, 0], walls[:, 0, 1]
    bx, by = walls[:, 1, 0] - ax, walls[:, 1, 1] - ay
    seg_len = np.maximum(np.sqrt(bx * bx + by * by), 1e-12)
    ux, uy = bx / seg_len, by / seg_len
    qx, qy = ox - ax, oy - ay  # (M, W)
    # the flat sides: |p| shrinks to radius while 0 <= s <= length
    p0 = qx * uy - qy * ux
    dp = dx * uy - dy * ux
    ap0 = np.abs(p0)
    closing = -np.sign(p0) * dp
    with np.errstate(divide="ignore", invalid="ignore"):
        t_side = np.where(ap0 <= radius, 0.0, (ap0 - radius) / closing)
    s_at = qx * ux + qy * uy + t_side * (dx * ux + dy * uy)
    best = np.where((t_side >= 0) & (s_at >= 0) & (s_at <= seg_len), t_side, np.inf)
    # the round ends: the ray against a circle of `radius` around each end
    for ex, ey in ((qx, qy), (qx - bx, qy - by)):
        along = -(ex * dx + ey * dy)
        c2 = ex * ex + ey * ey - radius * radius
        disc = along * along - c2
        t = np.where(c2 <= 0, 0.0, along - np.sqrt(np.maximum(disc, 0.0)))
        best = np.where((disc >= 0) & (t >= 0) & (t < best), t, best)
    return best


def _wall_hits(origin, direction, walls, beam_radius, wall_half, length):
    """Distance the beam's sphere travels before it meets a wall, inf if none within
    `length`. A wall the sphere already touches where the beam starts (a robot beside
    or facing a wall) stops the beam only where the beam's centre line runs into it.
    origin, direction (M, 2); walls (W, 2, 2) shared by all worlds -> (M,)."""
    if len(walls) == 0:
        return np.full(len(origin), np.inf)
    ox, oy, dx, dy = origin[:, :1], origin[:, 1:], direction[:, :1], direction[:, 1:]
    t = _capsule_entry(ox, oy, dx, dy, walls, beam_radius + wall_half)
    m, w = np.nonzero(t == 0.0)
    if len(m):
        t[m, w] = _capsule_entry(ox[m, 0], oy[m, 0], dx[m, 0], dy[m, 0], walls[w], wall_half)  # pairwise
    t[t > length] = np.inf
    return t.min(axis=-1)


@dataclass(frozen=True)
class Beams:
    """One decision's beams, one per robot (E, N); only the `firing` ones are cast."""

    origin: np.ndarray  # (E, N, 2) the middle of the robot's front
    direction: np.ndarray  # (E, N, 2) its heading, a unit vector
    firing: np.ndarray  # (E, N)
    length: float  # L: how far the sphere travels
    radius: float  # r: the sphere's radius

    @classmethod
    def ahead_of(cls, pos, angle, half_size: float, firing, length: float, radius: float) -> "Beams":
        """Beams of robots with square bodies of half side `half_size` at pos (E, N, 2) heading angle (E, N)."""
        heading = np.stack([np.cos(angle), np.sin(angle)], axis=-1)
        return cls(pos + heading * half_size, heading, firing, length, radius)


@dataclass(frozen=True)
class Targets:
    """What a beam can meet: robots and trash of its own world, seen as circles, and the
    walls, the same segments in every world, seen as capsules."""

    robots: np.ndarray  # (E, N, 2)
    robot_radius: float
    trash: np.ndarray  # (E, K, 2)
    trash_active: np.ndarray  # (E, K): on the floor (not waiting to reappear)
    item_radius: float
    walls: np.ndarray  # (W, 2, 2) centre segments
    wall_half: float  # half the wall thickness


@dataclass(frozen=True)
class Shot:
    """What stopped each robot's beam (E, N): NOTHING/TRASH/ROBOT/WALL, the index of the
    trash or robot hit (-1 otherwise), and how far the beam went (inf where it was not
    cast, `length` where nothing stopped it)."""

    kind: np.ndarray
    target: np.ndarray
    dist: np.ndarray


def fire(beams: Beams, at: Targets) -> Shot:
    """Cast the beam of every firing robot (only those: most robots hold fire most of the
    time)."""
    firing, length = beams.firing, beams.length
    E, N = firing.shape
    kind = np.full((E, N), NOTHING, dtype=np.int8)
    target = np.full((E, N), -1, dtype=np.int64)
    dist = np.full((E, N), np.inf)
    e, i = np.nonzero(firing)
    if len(e) == 0:
        return Shot(kind, target, dist)
    o, d = beams.origin[e, i], beams.direction[e, i]
    d_trash = _circle_hits(o, d, at.trash[e], at.item_radius + beams.radius, length)
    d_trash = np.where(at.trash_active[e], d_trash, np.inf)
    d_robot = _circle_hits(o, d, at.robots[e], at.robot_radius + beams.radius, length)
    d_robot[np.arange(len(e)), i] = np.inf  # a robot never shoots itself
    d_wall = _wall_hits(o, d, at.walls, beams.radius, at.wall_half, length)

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
    return Shot(kind, target, dist)
