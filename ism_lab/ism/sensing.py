"""What a robot observes (SPEC section 5).

The sensing area is a square of side `size` centred on the robot that turns with it; an
object is observed when its centre lies inside. Walls do not block sensing (as in the
paper and the ML-Agents grid sensor), unless `sensing.occlusion` is on: then an object
whose line of sight from the robot's centre crosses a wall's centre line is not
observed (`line_of_sight`). The local
observation is an egocentric grid over that square (rows along the robot's heading,
columns to its left) with channels robots, frozen robots, packages, trash, walls.
Everything is batched: robots (E, N, ...), objects (E, K, ...).
"""

from __future__ import annotations

import numpy as np

CHANNELS = ("robots", "frozen_robots", "packages", "trash", "walls")


def to_robot_frame(robots: np.ndarray, headings: np.ndarray, points: np.ndarray) -> np.ndarray:
    """Positions of points (E, K, 2) in each robot's frame (x forward, y left): (E, N, K, 2)."""
    c = np.cos(headings)[..., None]
    s = np.sin(headings)[..., None]
    dx = points[:, None, :, 0] - robots[:, :, None, 0]
    dy = points[:, None, :, 1] - robots[:, :, None, 1]
    return np.stack([dx * c + dy * s, -dx * s + dy * c], axis=-1)


def observed(rel: np.ndarray, size: float) -> np.ndarray:
    """Which objects lie inside each robot's sensing square: rel (E, N, K, 2) -> (E, N, K)."""
    half = size / 2
    return (np.abs(rel[..., 0]) < half) & (np.abs(rel[..., 1]) < half)


def observed_by(robots, headings, points, size: float, active=None, walls=None) -> np.ndarray:
    """(E, N, K) mask: robot n of world e observes object k (and it is on the floor; and,
    given walls (W, 2, 2), no wall stands between them)."""
    seen = observed(to_robot_frame(robots, headings, points), size)
    if active is not None:
        seen &= active[:, None, :]
    if walls is not None:
        e, n, k = np.nonzero(seen)
        seen[e, n, k] = line_of_sight(robots[e, n], points[e, k], np.asarray(walls, dtype=np.float64))
    return seen


def line_of_sight(a: np.ndarray, b: np.ndarray, walls: np.ndarray) -> np.ndarray:
    """For each pair of points a, b (M, 2): True unless the segment between them crosses
    one of the wall centre segments (W, 2, 2) -> (M,)."""
    if len(walls) == 0 or len(a) == 0:
        return np.ones(len(a), dtype=bool)
    px, py = a[:, :1], a[:, 1:]
    rx, ry = b[:, :1] - px, b[:, 1:] - py  # sight line, (M, 1)
    qx, qy = walls[:, 0, 0], walls[:, 0, 1]
    sx, sy = walls[:, 1, 0] - qx, walls[:, 1, 1] - qy  # walls, (W,)
    denom = rx * sy - ry * sx
    wx, wy = qx - px, qy - py
    with np.errstate(divide="ignore", invalid="ignore"):
        t = (wx * sy - wy * sx) / denom  # along the sight line
        u = (wx * ry - wy * rx) / denom  # along the wall
    crosses = (np.abs(denom) > 1e-12) & (t >= 0) & (t <= 1) & (u >= 0) & (u <= 1)
    return ~crosses.any(axis=1)


class LocalGridSensor:
    """Builds the egocentric local grid for every robot of a batch in a few numpy calls.
    `walls` (W, 2, 2): given, walls block the view (occlusion); None: they do not."""

    def __init__(
        self,
        size: float,
        cell: float,
        wall_raster: tuple[np.ndarray, float, float],
        thickness: float,
        walls: np.ndarray | None = None,
    ):
        self.size, self.cell = size, cell
        self.walls = walls
        self.cells = int(round(size / cell))
        C = self.cells
        centres = -size / 2 + (np.arange(C) + 0.5) * cell
        gx, gy = np.meshgrid(centres, centres, indexing="ij")
        self._cell_offsets = np.stack([gx.ravel(), gy.ravel()], axis=1)  # (C*C, 2), robot frame
        dist, self._lo, self._res = wall_raster
        # A cell shows a wall when a wall surface comes within half a cell of its centre.
        self._wall = dist < (thickness / 2 + cell / 2)
        self._wall_flat = self._wall.ravel()
        self._raster_offsets = (self._cell_offsets / self._res).astype(np.float32)
        self.shape = (len(CHANNELS), C, C)
        self.size_flat = len(CHANNELS) * C * C

    def _cell_index(self, rel: np.ndarray) -> np.ndarray:
        idx = ((rel + self.size / 2) * (1.0 / self.cell)).astype(np.int64)  # rel inside: >= 0
        np.clip(idx, 0, self.cells - 1, out=idx)
        return idx[..., 0] * self.cells + idx[..., 1]

    def grid(self, robots, headings, frozen, packages, package_active, trash, trash_active, out=None):
        """Returns (grid (E, N, 5*C*C) float32, packages_seen (E, N, P), trash_seen (E, N, T)).
        `out`: an (E, N, 5*C*C) float32 array (a view into the observation is fine) that
        the grid is written into and returned as the grid."""
        E, N = headings.shape
        P = packages.shape[1]
        CC = self.cells * self.cells
        per_robot = len(CHANNELS) * CC
        if out is None:
            out = np.empty((E, N, per_robot), dtype=np.float32)

        # Walls: look each cell centre up in the layout's wall raster (float32 raster
        # coordinates: a fraction of a raster cell of error is far below a grid cell).
        inv = 1.0 / self._res
        c, s = np.cos(headings).astype(np.float32)[..., None], np.sin(headings).astype(np.float32)[..., None]
        cx = ((robots[..., 0] - self._lo) * inv).astype(np.float32)[..., None]
        cy = ((robots[..., 1] - self._lo) * inv).astype(np.float32)[..., None]
        ox, oy = self._raster_offsets[:, 0], self._raster_offsets[:, 1]
        fx = cx + ox * c
        fx -= oy * s
        fy = cy + ox * s
        fy += oy * c
        R = self._wall.shape[0]
        ix, iy = fx.astype(np.int32), fy.astype(np.int32)
        np.clip(ix, 0, R - 1, out=ix)
        np.clip(iy, 0, R - 1, out=iy)
        ix *= R
        ix += iy
        out[..., : 4 * CC] = 0.0
        out[..., 4 * CC :] = np.take(self._wall_flat, ix)  # (E, N, C*C)

        # Every object (robots, then packages, then trash) against every robot. A cheap
        # axis-aligned test on the square's circumscribed box keeps a few percent of the
        # pairs; only those are rotated into the robot's frame.
        points = np.concatenate([robots, packages, trash], axis=1)
        active = np.concatenate([np.ones((E, N), dtype=bool), package_active, trash_active], axis=1)
        reach = self.size / 2 * 1.4143
        dx = points[:, None, :, 0] - robots[:, :, None, 0]
        dy = points[:, None, :, 1] - robots[:, :, None, 1]
        near = (np.abs(dx) < reach) & (np.abs(dy) < reach) & active[:, None, :]
        near[:, np.arange(N), np.arange(N)] = False  # a robot's own body is in its own state
        e, n, k = np.nonzero(near)
        c, s = np.cos(headings[e, n]), np.sin(headings[e, n])
        ddx, ddy = dx[e, n, k], dy[e, n, k]
        rel = np.stack([ddx * c + ddy * s, -ddx * s + ddy * c], axis=-1)
        inside = observed(rel, self.size)
        e, n, k, rel = e[inside], n[inside], k[inside], rel[inside]
        if self.walls is not None:
            clear = line_of_sight(robots[e, n], points[e, k], self.walls)
            e, n, k, rel = e[clear], n[clear], k[clear], rel[clear]
        seen = np.zeros(near.shape, dtype=bool)
        seen[e, n, k] = True
        cell = self._cell_index(rel)
        channel = np.where(k < N, 0, np.where(k < N + P, 2, 3))
        col = channel * CC + cell
        is_frozen_robot = (k < N) & frozen[e, np.minimum(k, N - 1)]
        np.add.at(out, (e, n, col), 1.0)
        np.add.at(out, (e[is_frozen_robot], n[is_frozen_robot], col[is_frozen_robot] + CC), 1.0)
        return out, seen[..., N : N + P], seen[..., N + P :]
