"""Walls hold robots at any speed.

At top speed a robot moves 0.66 units per physics step (0.94 diagonally). pymunk moves
bodies first and finds contacts after, so a robot driving into a wall would sink up to
that far into it (a 1-unit wall is 0.5 deep to its centre line) before the contact
pushes it back out over the next steps. Before every physics step this guard shortens
each robot's velocity toward every wall it could reach, so that the step ends with the
robot's square just touching the wall (at most `CONTACT_DEPTH` inside it). pymunk
then sees the contact and cancels the push as usual. Motion along a wall is untouched.

Geometry, in the robot's own frame where its square is [-h, h]^2: the distance from
the square to a wall's centre segment is reached at a corner of the square or at an
end of the segment (both are convex), minus the wall's half thickness. The (robot,
wall) pairs that can meet are found once per decision (`near`), the distances on every
physics step (`limit`).
"""

from __future__ import annotations

import numpy as np

CONTACT_DEPTH = 0.02  # how far into a wall a step may end: enough for pymunk to see the contact
SHOVE_SPEED = 10.0  # units/s a robot may gain within a decision from being shoved by another
_CORNER_X = np.array([1.0, 1.0, -1.0, -1.0])
_CORNER_Y = np.array([1.0, -1.0, 1.0, -1.0])


class WallGuard:
    def __init__(self, walls: np.ndarray, thickness: float, half_size: float):
        walls = np.asarray(walls, dtype=np.float64).reshape(-1, 2, 2)
        self.ax, self.ay = walls[:, 0, 0].copy(), walls[:, 0, 1].copy()  # (W,)
        self.bx, self.by = walls[:, 1, 0] - self.ax, walls[:, 1, 1] - self.ay  # a -> b
        self.len2 = np.maximum(self.bx * self.bx + self.by * self.by, 1e-12)
        self.w = thickness / 2
        self.h = half_size
        self._reach = half_size * np.sqrt(2.0) + self.w + CONTACT_DEPTH

    def near(self, pos: np.ndarray, vel: np.ndarray, duration: float, extra_speed: float):
        """The (robot, wall) pairs that could meet within `duration` seconds, for
        `limit`: robot rows (e * N + n) and each pair's wall; a robot is taken to go no
        faster than its speed now plus `extra_speed` (what its pushes add meanwhile)."""
        if len(self.ax) == 0:
            return None
        px, py = pos[..., 0].reshape(-1, 1), pos[..., 1].reshape(-1, 1)
        vx, vy = vel[..., 0].reshape(-1), vel[..., 1].reshape(-1)
        qx, qy = px - self.ax, py - self.ay  # (M, W)
        t = np.clip((qx * self.bx + qy * self.by) / self.len2, 0.0, 1.0)
        qx -= t * self.bx
        qy -= t * self.by
        reach = self._reach + (np.sqrt(vx * vx + vy * vy) + extra_speed + SHOVE_SPEED) * duration
        m, j = np.nonzero(qx * qx + qy * qy < (reach * reach)[:, None])
        if len(m) == 0:
            return None
        return m, self.ax[j], self.ay[j], self.bx[j], self.by[j], self.len2[j]

    def limit(self, pairs, pos: np.ndarray, angle: np.ndarray, vel: np.ndarray, dt: float) -> np.ndarray:
        """Velocities (E, N, 2) with the approach toward each wall of `pairs` cut to what
        ends the step touching it; pos (E, N, 2), angle (E, N) as the step begins."""
        if pairs is None:
            return vel
        m = pairs[0]
        v = vel.reshape(-1, 2).copy()
        gap, nx, ny = self._gaps(pos.reshape(-1, 2)[m], angle.reshape(-1)[m], *pairs[1:])
        allowed = np.maximum(gap + CONTACT_DEPTH, 0.0) / dt
        # Two walls near one robot (a corner): take the worst first, then look again.
        for _ in range(3):
            excess = -(v[m, 0] * nx + v[m, 1] * ny) - allowed  # approach - allowed
            rows = np.flatnonzero(excess > 1e-12)
            if len(rows) == 0:
                break
            rows = rows[np.lexsort((-excess[rows], m[rows]))]  # per robot, worst first
            rows = rows[np.unique(m[rows], return_index=True)[1]]
            v[m[rows], 0] += excess[rows] * nx[rows]
            v[m[rows], 1] += excess[rows] * ny[rows]
        return v.reshape(vel.shape)

    def _gaps(self, p: np.ndarray, angle: np.ndarray, ax, ay, bx, by, len2):
        """Distance from each robot's square to its wall's surface (K,), and the unit
        normal (nx, ny) from the wall toward the robot, in world coordinates; the wall
        of pair k starts at (ax, ay)[k] and runs by (bx, by)[k]."""
        c, s = np.cos(angle), np.sin(angle)
        ox, oy = ax - p[:, 0], ay - p[:, 1]
        Ax, Ay = ox * c + oy * s, -ox * s + oy * c  # wall start, robot frame
        Dx, Dy = bx * c + by * s, -bx * s + by * c  # start -> end
        h = self.h
        # six candidate square -> segment vectors (6, K): the two segment ends against the
        # square, then each corner of the square against the segment
        ex, ey = np.stack([Ax, Ax + Dx]), np.stack([Ay, Ay + Dy])
        kx, ky = _CORNER_X[:, None] * h, _CORNER_Y[:, None] * h
        t = np.clip(((kx - Ax) * Dx + (ky - Ay) * Dy) / len2, 0.0, 1.0)
        vx = np.concatenate([ex - np.clip(ex, -h, h), Ax + t * Dx - kx])
        vy = np.concatenate([ey - np.clip(ey, -h, h), Ay + t * Dy - ky])
        d2 = vx * vx + vy * vy
        best = d2.argmin(axis=0)
        cols = np.arange(len(p))
        vx, vy, d = vx[best, cols], vy[best, cols], np.sqrt(d2[best, cols])
        inv = 1.0 / np.maximum(d, 1e-12)
        nx_rf, ny_rf = -vx * inv, -vy * inv  # wall -> robot
        return d - self.w, nx_rf * c - ny_rf * s, nx_rf * s + ny_rf * c
