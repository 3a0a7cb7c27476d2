"""A batch of E worlds stepped together: one decision of every robot in every world.

Physics (robots vs walls and each other) runs in pymunk (`physics.py`), driven by
FoodCollector's movement rule (`motion.py`) with walls guarded at speed (`wall_guard.py`);
everything else runs in numpy over all worlds at once: pickups swept over the decision
(`touch.py`), the laser (`laser.py`), Eq. 1 rewards (`rewards.py`), respawns (`items.py`)
and per-robot episode bookkeeping.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ism_lab.config import WorldConfig
from ism_lab.errors import UserError
from ism_lab.layouts import Layout
from ism_lab.world import laser, motion, touch
from ism_lab.world.items import ItemSlots, sample_free
from ism_lab.world.physics import RobotPhysics
from ism_lab.world.rewards import eq1_reward
from ism_lab.world.wall_guard import WallGuard

EPISODE_STATS = ("reward", "length", "packages", "trash_cleaned", "robots_shot", "trash_touched")


@dataclass
class StepEvents:
    """What happened in one decision, per robot (E, N)."""

    reward: np.ndarray
    packages: np.ndarray
    trash_cleaned: np.ndarray
    robots_shot: np.ndarray
    trash_touched: np.ndarray
    done: np.ndarray            # (E,) the episode of that world ended (the caller resets it)
    episodes: dict              # EPISODE_STATS -> 1-D arrays, one entry per ended robot-episode


def _action_signs(actions: np.ndarray):
    """Branch values 0 = none, 1 = forward / right / rotate right, 2 = back / left / rotate left."""
    sign = np.array([0.0, 1.0, -1.0])
    return sign[actions[..., 0]], sign[actions[..., 1]], sign[actions[..., 2]], actions[..., 3] == 1


def _nearest_per_item(e: np.ndarray, k: np.ndarray, d: np.ndarray) -> np.ndarray:
    """Indices into the (world e, item k, distance d) claims that win: per item, the
    claim with the smallest distance."""
    order = np.lexsort((d, k, e))
    key = e[order] * (int(k.max(initial=0)) + 1) + k[order]
    _, first = np.unique(key, return_index=True)
    return order[first]


class BatchWorld:
    def __init__(self, cfg: WorldConfig, layout: Layout, n_envs: int, n_robots: int, seed: int = 0):
        if n_envs < 1:
            raise UserError(f"n_envs must be at least 1 (got {n_envs})")
        if not 1 <= n_robots <= 64:
            raise UserError(f"team size must be between 1 and 64 robots (got {n_robots})")
        self.cfg = cfg
        self.n_envs = n_envs
        self.rng = np.random.default_rng(seed)
        self._set_layout(layout)
        self.physics = RobotPhysics(n_envs, self.walls, layout.thickness, cfg.robot_size, cfg.robot_mass)
        self.wall_guard = WallGuard(self.walls, layout.thickness, cfg.robot_size / 2)
        self.packages = ItemSlots(n_envs, cfg.n_packages)
        self.trash = ItemSlots(n_envs, cfg.n_trash)
        self._build_team(n_robots)
        for slots in (self.packages, self.trash):
            slots.pos[:] = self._sample_item_points(slots.pos.shape[:2])

    # ----- layout and team ---------------------------------------------------------------
    def _set_layout(self, layout: Layout) -> None:
        self.layout = layout
        self.walls = layout.walls
        half = self.cfg.spawn_half
        self._robot_cells = layout.spawn_cells(self.robot_radius * 1.05, half)
        self._item_cells = layout.spawn_cells(self.cfg.item_radius, half)
        if len(self._robot_cells) == 0 or len(self._item_cells) == 0:
            raise UserError(f"layout {layout.name!r} leaves no free space to spawn robots or items")

    @property
    def robot_radius(self) -> float:
        """Radius of the circle around a robot's square body."""
        return self.cfg.robot_size * 0.7072

    @property
    def n_robots(self) -> int:
        return self.pos.shape[1]

    def _build_team(self, n: int) -> None:
        E = self.n_envs
        self.physics.clear_robots()
        self.pos = np.zeros((E, n, 2))
        self.angle = np.zeros((E, n))
        self.vel = np.zeros((E, n, 2))
        for e in range(E):
            for _ in range(n):
                self.physics.add_robot(e, (0.0, 0.0), 0.0)
        self.frozen_left = np.zeros((E, n), dtype=np.int64)
        self.laser_on = np.zeros((E, n), dtype=bool)
        self.laser_length = np.zeros((E, n))
        self.t = np.zeros(E, dtype=np.int64)
        self.stats = {k: np.zeros((E, n)) for k in EPISODE_STATS}
        self._place_robots(np.ones(E, dtype=bool))

    def set_team_size(self, n: int) -> None:
        if not 1 <= n <= 64:
            raise UserError(f"team size must be between 1 and 64 robots (got {n})")
        self._build_team(n)

    def set_layout(self, layout: Layout) -> None:
        """Swap the walls of every world, then start fresh episodes with new items."""
        self._set_layout(layout)
        self.physics.set_walls(self.walls, layout.thickness)
        self.wall_guard = WallGuard(self.walls, layout.thickness, self.cfg.robot_size / 2)
        for slots in (self.packages, self.trash):
            slots.pos[:] = self._sample_item_points(slots.pos.shape[:2])
            slots.timer[:] = 0
        self.reset_worlds(np.ones(self.n_envs, dtype=bool))

    # ----- placement ---------------------------------------------------------------------
    def _sample_item_points(self, shape) -> np.ndarray:
        n = int(np.prod(shape))
        return sample_free(self.rng, self._item_cells, self.layout_res, n).reshape(*shape, 2)

    @property
    def layout_res(self) -> float:
        return self.layout.wall_distance_raster()[2]

    def _place_robots(self, worlds: np.ndarray) -> None:
        """Re-place the robots of the chosen worlds at random free, non-overlapping points
        with random headings (SPEC section 1), at rest."""
        idx = np.flatnonzero(worlds)
        if len(idx) == 0:
            return
        n = self.n_robots
        pts = sample_free(self.rng, self._robot_cells, self.layout_res, len(idx) * n).reshape(len(idx), n, 2)
        min_gap = 2 * self.robot_radius
        for _ in range(200):
            d = np.linalg.norm(pts[:, :, None] - pts[:, None, :], axis=-1)
            d[:, np.arange(n), np.arange(n)] = np.inf
            clash = (d < min_gap).any(axis=2)
            clash &= np.cumsum(clash, axis=1) > 1 if n > 1 else clash  # keep the first of a pair
            if not clash.any():
                break
            k = int(clash.sum())
            pts[clash] = sample_free(self.rng, self._robot_cells, self.layout_res, k)
        self.pos[idx] = pts
        self.angle[idx] = self.rng.uniform(-np.pi, np.pi, size=(len(idx), n))
        self.vel[idx] = 0.0
        self.frozen_left[idx] = 0
        self.laser_on[idx] = False
        self.physics.set_poses(self.pos, self.angle, self.vel)

    def reset_worlds(self, worlds: np.ndarray) -> None:
        """Start a new episode in the chosen worlds: robots re-placed; items keep running."""
        self._place_robots(worlds)
        self.t[worlds] = 0
        for v in self.stats.values():
            v[worlds] = 0.0

    # ----- one decision ------------------------------------------------------------------
    def step(self, actions: np.ndarray) -> StepEvents:
        cfg = self.cfg
        frozen = self.frozen_left > 0
        fwd, side, rot, fire = _action_signs(actions)
        fire &= ~frozen
        angvel = cfg.turn_speed * -rot * ~frozen  # rotate right = clockwise = negative angle
        path, headings = self._move(fwd, side, angvel, fire, frozen)

        # Items touched at any moment of the decision: packages are collected, trash is
        # used up (both reappear).
        packages = self._touch(self.packages, path, headings)
        trash_touched = self._touch(self.trash, path, headings)

        # The laser acts once per decision on the first thing along the beam.
        heading = np.stack([np.cos(self.angle), np.sin(self.angle)], axis=-1)
        origin = self.pos + heading * (cfg.robot_size / 2)
        kind, target, dist = laser.fire(origin, heading, fire, self.pos, cfg.robot_size / 2,
                                        self.trash.pos, self.trash.active, cfg.item_radius,
                                        self.walls, self.layout.thickness / 2, cfg.laser.length, cfg.laser.radius)
        self.laser_on = fire
        self.laser_length = np.where(fire, dist, 0.0)
        trash_cleaned = self._clean(kind, target, dist)
        robots_shot = (kind == laser.ROBOT).astype(np.float64)
        self.frozen_left[frozen] -= 1
        hit_e, hit_i = np.nonzero(kind == laser.ROBOT)
        victims_e, victims_j = hit_e, target[hit_e, hit_i]
        not_frozen = self.frozen_left[victims_e, victims_j] == 0
        self.frozen_left[victims_e[not_frozen], victims_j[not_frozen]] = cfg.laser.freeze_decisions

        self._tick_respawns()
        reward = eq1_reward(cfg.rewards, packages, trash_cleaned, robots_shot, trash_touched)

        st = self.stats
        st["reward"] += reward
        st["length"] += 1
        st["packages"] += packages
        st["trash_cleaned"] += trash_cleaned
        st["robots_shot"] += robots_shot
        st["trash_touched"] += trash_touched
        self.t += 1
        done = self.t >= cfg.episode_length
        episodes = {k: v[done].ravel().copy() for k, v in st.items()}
        return StepEvents(reward, packages, trash_cleaned, robots_shot, trash_touched, done, episodes)

    def _move(self, fwd, side, angvel, fire, frozen) -> tuple[np.ndarray, np.ndarray]:
        """The decision's physics steps (motion.py's MoveAgent on each). Returns where
        every robot was when each step began and where it ended (S+1, E, N, 2), and its
        headings then (S+1, E, N), for the swept touch test."""
        cfg = self.cfg
        dt, S = cfg.physics_dt, cfg.physics_steps_per_decision
        E, N = self.n_envs, self.n_robots
        path = np.empty((S + 1, E, N, 2))
        headings = np.empty((S + 1, E, N))
        force_scale = cfg.robot_mass / dt  # a velocity change per step, as a force
        pos, angle, vel = self.pos, self.angle, self.physics.velocities()
        # walls a robot could reach this decision: its speed now plus what S pushes add
        near = self.wall_guard.near(pos, vel, cfg.decision_dt, extra_speed=cfg.accel * S)
        move = motion.MoveAgent(cfg, angle, angvel, fwd, side, fire, frozen)
        for k in range(S):
            if k:
                pos, angle, vel = self.physics.poses()
            path[k], headings[k] = pos, angle
            v, dv = move.step(k, vel)
            v = self.wall_guard.limit(near, pos, angle, v, dt)
            self.physics.drive(v, angvel, dv * force_scale)
            self.physics.step(dt)
        self.pos, angle, vel = self.physics.poses()
        self.angle = (angle + np.pi) % (2 * np.pi) - np.pi
        path[S], headings[S] = self.pos, self.angle
        if cfg.max_speed is not None:  # as the next step will move
            speed = np.sqrt((vel * vel).sum(-1, keepdims=True))
            vel = vel * np.minimum(1.0, cfg.max_speed / np.maximum(speed, 1e-12))
        self.vel = vel
        return path, headings

    def _touch(self, slots: ItemSlots, path: np.ndarray, headings: np.ndarray) -> np.ndarray:
        """Items whose circle the robot's square met during the decision are consumed by
        the robot that touched first (the nearer on a tie). Returns the count per robot (E, N)."""
        counts = np.zeros((self.n_envs, self.n_robots))
        if slots.pos.shape[1] == 0:
            return counts
        e, n, k, key = touch.swept_contacts(path, headings, slots.pos, slots.active,
                                            self.cfg.robot_size / 2, self.cfg.item_radius)
        if len(e) == 0:
            return counts
        win = _nearest_per_item(e, k, key)
        np.add.at(counts, (e[win], n[win]), 1.0)
        taken = np.zeros(slots.alive.shape, dtype=bool)
        taken[e[win], k[win]] = True
        self._consume(slots, taken)
        return counts

    def _clean(self, kind, target, dist) -> np.ndarray:
        """Trash hit by a beam is cleaned; if two beams hit one trash, the nearer robot
        cleans it. Returns the count per robot (E, N)."""
        counts = np.zeros(kind.shape)
        e_idx, i_idx = np.nonzero(kind == laser.TRASH)
        if len(e_idx) == 0:
            return counts
        t_idx = target[e_idx, i_idx]
        win = _nearest_per_item(e_idx, t_idx, dist[e_idx, i_idx])
        counts[e_idx[win], i_idx[win]] = 1.0
        taken = np.zeros(self.trash.alive.shape, dtype=bool)
        taken[e_idx[win], t_idx[win]] = True
        self._consume(self.trash, taken)
        return counts

    def _consume(self, slots: ItemSlots, taken: np.ndarray) -> None:
        delay = self.cfg.respawn_delay
        if delay > 0:
            slots.timer[taken] = delay
        else:
            slots.pos[taken] = self._sample_item_points((int(taken.sum()),))

    def _tick_respawns(self) -> None:
        if self.cfg.respawn_delay <= 0:
            return
        for slots in (self.packages, self.trash):
            waiting = slots.alive & (slots.timer > 0)
            if waiting.any():
                slots.timer[waiting] -= self.cfg.decision_dt
                due = waiting & (slots.timer <= 1e-9)
                slots.timer[due] = 0.0
                slots.pos[due] = self._sample_item_points((int(due.sum()),))

    # ----- live editing (the dashboard's tools) -----------------------------------------
    def check_point(self, xy, clearance: float) -> np.ndarray:
        p = np.asarray(xy, dtype=float).reshape(2)
        if not np.all(np.isfinite(p)):
            raise UserError(f"point {tuple(p)} is not a finite position")
        h = self.cfg.floor / 2
        if np.any(np.abs(p) > h):
            raise UserError(f"point ({p[0]:.1f}, {p[1]:.1f}) is outside the floor [-{h:g}, {h:g}]^2")
        if not self.layout.is_free(p[None], clearance)[0]:
            raise UserError(f"point ({p[0]:.1f}, {p[1]:.1f}) is inside or too close to a wall")
        return p

    def place_robot(self, e: int, i: int, xy, heading: float = 0.0) -> None:
        """Put robot i of world e at xy with a heading (radians), at rest."""
        if not 0 <= i < self.n_robots:
            raise UserError(f"no robot {i} (team of {self.n_robots})")
        p = self.check_point(xy, self.robot_radius)
        self.pos[e, i] = p
        self.angle[e, i] = heading
        self.vel[e, i] = 0.0
        self.physics.set_poses(self.pos, self.angle, self.vel)

    def place_item(self, e: int, kind: str, xy) -> int:
        slots = self._slots(kind)
        p = self.check_point(xy, self.cfg.item_radius)
        k = slots.free_slot(e)
        slots.pos[e, k] = p
        slots.alive[e, k] = True
        slots.timer[e, k] = 0.0
        return k

    def remove_nearest(self, e: int, xy, kinds=("package", "trash", "robot")) -> tuple[str, int] | None:
        """Remove the object nearest to xy in world e (a robot only if more than one is left)."""
        p = np.asarray(xy, dtype=float).reshape(2)
        best = None
        for kind in kinds:
            if kind == "robot":
                if self.n_robots <= 1:
                    continue
                cand, ok = self.pos[e], np.ones(self.n_robots, dtype=bool)
            else:
                slots = self._slots(kind)
                cand, ok = slots.pos[e], slots.active[e]
            if not ok.any():
                continue
            d = np.where(ok, np.linalg.norm(cand - p, axis=1), np.inf)
            j = int(d.argmin())
            if best is None or d[j] < best[0]:
                best = (d[j], kind, j)
        if best is None:
            return None
        _, kind, j = best
        if kind == "robot":
            self.remove_robot(e, j)
        else:
            slots = self._slots(kind)
            slots.alive[e, j] = False
            slots.timer[e, j] = 0.0
        return kind, j

    def respawn_items(self, e: int) -> None:
        for slots in (self.packages, self.trash):
            alive = slots.alive[e]
            slots.pos[e, alive] = self._sample_item_points((int(alive.sum()),))
            slots.timer[e, alive] = 0.0

    def _single_world(self, what: str) -> None:
        if self.n_envs != 1:
            raise UserError(f"{what} needs a single world (this batch has {self.n_envs}); "
                            "use set_team_size for a whole batch")

    def add_robot(self, e: int, xy, heading: float = 0.0) -> int:
        self._single_world("adding a robot")
        if self.n_robots >= 64:
            raise UserError("a team has at most 64 robots")
        p = self.check_point(xy, self.robot_radius)
        if self.n_robots and np.min(np.linalg.norm(self.pos[e] - p, axis=1)) < 2 * self.robot_radius:
            raise UserError(f"point ({p[0]:.1f}, {p[1]:.1f}) is on top of another robot")
        self.physics.add_robot(e, p, heading)
        grow = lambda a, v: np.concatenate([a, np.full((1, 1) + a.shape[2:], v, dtype=a.dtype)], axis=1)
        self.pos = grow(self.pos, 0.0)
        self.pos[e, -1] = p
        self.angle = grow(self.angle, heading)
        self.vel = grow(self.vel, 0.0)
        self.frozen_left = grow(self.frozen_left, 0)
        self.laser_on = grow(self.laser_on, False)
        self.laser_length = grow(self.laser_length, 0.0)
        self.stats = {k: grow(v, 0.0) for k, v in self.stats.items()}
        return self.n_robots - 1

    def remove_robot(self, e: int, index: int) -> None:
        self._single_world("removing a robot")
        if self.n_robots <= 1:
            raise UserError("the last robot cannot be removed")
        if not 0 <= index < self.n_robots:
            raise UserError(f"no robot {index} (team of {self.n_robots})")
        self.physics.remove_robot(e, index)
        drop = lambda a: np.delete(a, index, axis=1)
        self.pos, self.angle, self.vel = drop(self.pos), drop(self.angle), drop(self.vel)
        self.frozen_left, self.laser_on, self.laser_length = (
            drop(self.frozen_left), drop(self.laser_on), drop(self.laser_length))
        self.stats = {k: drop(v) for k, v in self.stats.items()}

    def _slots(self, kind: str) -> ItemSlots:
        if kind == "package":
            return self.packages
        if kind == "trash":
            return self.trash
        raise UserError(f"unknown item kind {kind!r}; use 'package' or 'trash'")

    def snapshot(self, e: int = 0) -> dict:
        """SPEC section 9: the state of world e as numpy arrays; never changes the world."""
        return {
            "robots": self.pos[e].copy(),
            "headings": self.angle[e].copy(),
            "frozen": (self.frozen_left[e] > 0).copy(),
            "lasers": self.laser_on[e].copy(),
            "laser_lengths": self.laser_length[e].copy(),
            "packages": self.packages.pos[e][self.packages.active[e]].copy(),
            "trash": self.trash.pos[e][self.trash.active[e]].copy(),
            "walls": self.walls.copy(),
            "step": int(self.t[e]),
        }
