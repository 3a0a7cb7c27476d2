"""Robots against walls and each other, on pymunk.

All E worlds of a batch share ONE pymunk Space: world e sits on a square grid of worlds
spaced wider than their walls reach (`tile_spacing`), so worlds never touch, and a
single `space.step` advances them all with no per-world Python. Robots are the only
dynamic bodies; velocities go in and poses come out through `pymunk.batch` as whole
arrays.
"""

from __future__ import annotations

import math

import numpy as np
import pymunk
import pymunk.batch as pb

# The spacing every batch had before it was derived from the walls. Kept wherever it
# leaves room: the offsets enter pymunk's arithmetic, so another spacing would change
# the last bits of every pose and the same seed would no longer give the same run.
MIN_TILE = 250.0
# Empty ground between the outer wall surfaces of neighbouring worlds. A robot never
# leaves its own walls, so any gap keeps worlds apart; 1 keeps 250 up to a 248 floor.
TILE_GAP = 1.0

_DRIVE = pb.BodyFields.VELOCITY | pb.BodyFields.ANGULAR_VELOCITY | pb.BodyFields.FORCE
_POSE = pb.BodyFields.POSITION | pb.BodyFields.ANGLE | pb.BodyFields.VELOCITY
_ALL = pb.BodyFields.POSITION | pb.BodyFields.ANGLE | pb.BodyFields.VELOCITY | pb.BodyFields.ANGULAR_VELOCITY


def tile_spacing(walls: np.ndarray, thickness: float) -> float:
    """Distance between the origins of neighbouring worlds whose wall centre segments
    (W, 2, 2), each `thickness` thick, are given in the world's own frame."""
    reach = float(np.abs(walls).max(initial=0.0)) + thickness / 2  # farthest wall surface from the origin
    return max(MIN_TILE, 2 * reach + TILE_GAP)


class RobotPhysics:
    def __init__(self, n_envs: int, walls: np.ndarray, thickness: float, robot_size: float, robot_mass: float):
        self.n_envs = n_envs
        self.size = robot_size
        self.mass = robot_mass
        self.offsets = np.zeros((n_envs, 2))
        self.space = pymunk.Space()
        self.space.iterations = 10
        # Overlap pymunk leaves between bodies at rest (its default is 0.1): robots pressed
        # together or against a wall (see wall_guard.py) stay within 0.02 of touching.
        self.space.collision_slop = 0.02
        self._walls: list[list[pymunk.Shape]] = [[] for _ in range(n_envs)]
        self.bodies: list[list[pymunk.Body]] = [[] for _ in range(n_envs)]
        # Two pymunk buffers for the life of the space, one to read into and one that points
        # at our arrays to write from. Never a new one per call: pymunk 7.3's batch.Buffer
        # never frees the C arrays it allocates (about 150 bytes each), and a buffer per
        # physics step grew a long dashboard session's trainer by 100 MB in 30 minutes.
        # The write buffer is never read into: pymunk would realloc our numpy memory.
        self._buf = pb.Buffer()
        self._write = pb.Buffer()
        self._order: np.ndarray | None = None
        self.set_walls(walls, thickness)

    # ----- building -------------------------------------------------------------------
    def set_walls(self, walls: np.ndarray, thickness: float) -> None:
        """The same walls in every world, the worlds spaced for them (robots keep their
        poses and velocities in their own world's frame)."""
        for shapes in self._walls:
            if shapes:
                self.space.remove(*shapes)
        self._walls = []
        self._space_worlds(tile_spacing(walls, thickness))
        for e in range(self.n_envs):
            off = self.offsets[e]
            shapes = []
            for a, b in walls:
                seg = pymunk.Segment(self.space.static_body, tuple(a + off), tuple(b + off), thickness / 2)
                seg.friction = 0.0
                shapes.append(seg)
            self.space.add(*shapes)
            self._walls.append(shapes)

    def _space_worlds(self, tile: float) -> None:
        """World e at (e % cols, e // cols) * tile, on a square grid of worlds."""
        cols = max(1, int(math.ceil(math.sqrt(self.n_envs))))
        e = np.arange(self.n_envs)
        offsets = np.stack([(e % cols) * tile, (e // cols) * tile], axis=1).astype(np.float64)
        if np.array_equal(offsets, self.offsets):
            return
        has_robots = any(self.bodies)
        if has_robots:
            pos, angle, vel = self.poses()
        self.offsets = offsets
        if has_robots:
            self.set_poses(pos, angle, vel)

    def add_robot(self, e: int, pos, angle: float) -> None:
        # Infinite moment: collisions never spin a robot, only the rotate action does.
        body = pymunk.Body(self.mass, float("inf"))
        body.position = tuple(np.asarray(pos, dtype=float) + self.offsets[e])
        body.angle = float(angle)
        shape = pymunk.Poly.create_box(body, (self.size, self.size))
        shape.friction = 0.0
        self.space.add(body, shape)
        self.bodies[e].append(body)
        self._order = None

    def remove_robot(self, e: int, index: int) -> None:
        body = self.bodies[e].pop(index)
        self.space.remove(body, *body.shapes)
        self._order = None

    def clear_robots(self) -> None:
        for e in range(self.n_envs):
            while self.bodies[e]:
                self.remove_robot(e, len(self.bodies[e]) - 1)

    @property
    def n_robots(self) -> int:
        return len(self.bodies[0])

    def _rows(self) -> np.ndarray:
        """Row of each robot (e, i) in pymunk's body iteration order, cached until the
        set of bodies changes."""
        if self._order is None:
            self._buf.clear()
            pb.get_space_bodies(self.space, pb.BodyFields.BODY_ID, self._buf)
            ids = np.frombuffer(self._buf.int_buf(), dtype=np.uintp)
            row_of = {int(b): r for r, b in enumerate(ids)}
            self._order = np.array([[row_of[b.id] for b in bodies] for bodies in self.bodies], dtype=np.int64)
            self._n_rows = len(ids)
        return self._order

    # ----- stepping ---------------------------------------------------------------------
    def velocities(self) -> np.ndarray:
        rows = self._rows()
        self._buf.clear()
        pb.get_space_bodies(self.space, pb.BodyFields.VELOCITY, self._buf)
        v = np.frombuffer(self._buf.float_buf(), dtype=np.float64).reshape(-1, 2)
        return v[rows]  # (E, N, 2)

    def drive(self, vel: np.ndarray, angvel: np.ndarray, force: np.ndarray) -> None:
        """Set velocity, spin and force of every robot for the next physics step. The
        push of an action goes in as a force, not a velocity: pymunk moves bodies with
        their velocity *before* solving contacts, so a velocity aimed into a wall would
        sink the robot into it; a force is cancelled by the contact in the same step."""
        rows = self._rows()
        data = np.zeros((self._n_rows, 5))
        data[rows, 0:2] = vel
        data[rows, 2] = angvel
        data[rows, 3:5] = force
        self._set_bodies(_DRIVE, data)

    def _set_bodies(self, fields, data: np.ndarray) -> None:
        self._write.set_float_buf(data.ravel())  # keeps `data` alive until the next call
        pb.set_space_bodies(self.space, fields, self._write)

    def step(self, dt: float) -> None:
        self.space.step(dt)

    def poses(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(positions (E, N, 2) in each world's own frame, angles (E, N), velocities (E, N, 2))."""
        rows = self._rows()
        self._buf.clear()
        pb.get_space_bodies(self.space, _POSE, self._buf)
        d = np.frombuffer(self._buf.float_buf(), dtype=np.float64).reshape(-1, 5)[rows]
        return d[..., 0:2] - self.offsets[:, None, :], d[..., 2], d[..., 3:5]

    def set_poses(self, pos: np.ndarray, angle: np.ndarray, vel: np.ndarray) -> None:
        """Teleport every robot (E, N, ...) and set its velocity; spin stops."""
        rows = self._rows()
        self._buf.clear()
        pb.get_space_bodies(self.space, _ALL, self._buf)
        data = np.frombuffer(self._buf.float_buf(), dtype=np.float64).reshape(-1, 6).copy()
        data[rows, 0:2] = pos + self.offsets[:, None, :]
        data[rows, 2] = angle
        data[rows, 3:5] = vel
        data[rows, 5] = 0.0
        self._set_bodies(_ALL, data)
        for bodies in self.bodies:
            for b in bodies:
                self.space.reindex_shapes_for_body(b)
