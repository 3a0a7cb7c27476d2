"""A batch of E worlds stepped together: one decision of every robot in every world.

Physics (robots vs walls and each other) runs in pymunk (`physics.py`), driven by
FoodCollector's movement rule (`motion.py`) with walls guarded at speed (`wall_guard.py`);
everything else runs in numpy over all worlds at once: pickups swept over the decision
(`touch.py`), the laser (`laser.py`), Eq. 1 rewards (`rewards.py`), respawns (`items.py`)
and per-robot episode bookkeeping. Every robot's state lives in `robots.py`; the
dashboard's edits between decisions live in `editing.py`; a layout that changes with the
world's clock (doors, moving walls, density, switches) is followed by `changing.py`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ism_lab.config import WorldConfig
from ism_lab.errors import UserError
from ism_lab.layouts import Layout
from ism_lab.world import changing, laser, motion, touch
from ism_lab.world.items import ItemSlots, sample_free, slot_stream_points
from ism_lab.world.physics import RobotPhysics
from ism_lab.world.rewards import eq1_reward
from ism_lab.world.robots import RobotState, check_team_size
from ism_lab.world.wall_guard import WallGuard


def robot_radius(cfg: WorldConfig) -> float:
    """Radius of the circle around a robot's square body (its clearance from walls)."""
    return cfg.robot_size * 0.7072


@dataclass
class StepEvents:
    """What happened in one decision, per robot (E, N)."""

    reward: np.ndarray
    packages: np.ndarray
    trash_cleaned: np.ndarray
    robots_shot: np.ndarray
    trash_touched: np.ndarray
    done: np.ndarray  # (E,) the episode of that world ended (the caller resets it)
    episodes: dict  # robots.EPISODE_STATS -> 1-D arrays, one entry per ended robot-episode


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
    def __init__(
        self,
        cfg: WorldConfig,
        layout: Layout,
        n_envs: int,
        n_robots: int,
        seed: int = 0,
        respawn_seed: int | None = None,
    ):
        """`respawn_seed`: items respawn from streams of their own slots (see items.py), so
        that worlds built alike stay alike whatever their robots do (the arena)."""
        if n_envs < 1:
            raise UserError(f"n_envs must be at least 1 (got {n_envs})")
        check_team_size(n_robots)
        self.cfg = cfg
        self.n_envs = n_envs
        self.rng = np.random.default_rng(seed)
        self.respawn_seed = respawn_seed
        # The world's clock: decisions since it was built, never reset by an episode. A
        # changing layout is followed when it reaches `next_change` (None: never).
        self.clock = 0
        self.base_layout = layout
        self.next_change: int | None = None
        self.density: tuple[int | None, int | None] = (None, None)  # the counts set last (None: the config's)
        self._set_layout(changing.layout_at(layout, 0))
        self.physics = RobotPhysics(n_envs, self.walls, self.layout.thickness, cfg.robot_size, cfg.robot_mass)
        self.wall_guard = WallGuard(self.walls, self.layout.thickness, cfg.robot_size / 2)
        most_p, most_t = changing.most_items(layout)
        self.packages = ItemSlots(n_envs, max(cfg.n_packages, most_p), kind=0)
        self.trash = ItemSlots(n_envs, max(cfg.n_trash, most_t), kind=1)
        self._build_team(n_robots)
        for slots in (self.packages, self.trash):
            slots.pos[:] = self.sample_item_points(slots.pos.shape[:2])
        if layout.changes is not None:
            changing.follow_clock(self)

    # ----- layout and team ---------------------------------------------------------------
    def _set_layout(self, layout: Layout) -> None:
        half = self.cfg.spawn_half
        robot_cells = layout.spawn_cells(self.robot_radius * 1.05, half)
        item_cells = layout.spawn_cells(self.cfg.item_radius, half)
        if len(robot_cells) == 0 or len(item_cells) == 0:
            raise UserError(f"layout {layout.name!r} leaves no free space to spawn robots or items")
        self.layout = layout
        self.walls = layout.walls
        self.robot_cells, self.item_cells = robot_cells, item_cells

    def install_walls(self, layout: Layout) -> None:
        """The walls of `layout` in every world (physics, the guard, where things spawn);
        robots and items stay where they are."""
        self._set_layout(layout)
        self.physics.set_walls(self.walls, layout.thickness)
        self.wall_guard = WallGuard(self.walls, layout.thickness, self.cfg.robot_size / 2)

    @property
    def robot_radius(self) -> float:
        """Radius of the circle around a robot's square body."""
        return robot_radius(self.cfg)

    @property
    def n_robots(self) -> int:
        return self.robots.n_robots  # type: ignore[attr-defined]  # RobotState's property; mypy sees its InitVar

    # The robots' arrays as the sensors and tests read them (the world itself goes through `robots`).
    @property
    def pos(self) -> np.ndarray:
        return self.robots.pos

    @property
    def angle(self) -> np.ndarray:
        return self.robots.angle

    @property
    def vel(self) -> np.ndarray:
        return self.robots.vel

    @property
    def frozen_left(self) -> np.ndarray:
        return self.robots.frozen_left

    @property
    def laser_on(self) -> np.ndarray:
        return self.robots.laser_on

    @property
    def stats(self) -> dict[str, np.ndarray]:
        return self.robots.stats

    def _build_team(self, n: int) -> None:
        E = self.n_envs
        self.physics.clear_robots()
        self.robots = RobotState(E, n)
        for e in range(E):
            for _ in range(n):
                self.physics.add_robot(e, (0.0, 0.0), 0.0)
        self.t = np.zeros(E, dtype=np.int64)
        self._place_robots(np.ones(E, dtype=bool))

    def set_team_size(self, n: int) -> None:
        self._build_team(check_team_size(n))

    def set_layout(self, layout: Layout) -> None:
        """Swap the walls of every world, then start fresh episodes with new items. A
        changing layout stands as it does at the world's clock, and changes on from there."""
        was_changing = self.base_layout.changes is not None
        self.base_layout = layout
        self.next_change = None
        self.install_walls(changing.layout_at(layout, self.clock))
        for slots in (self.packages, self.trash):
            slots.pos[:] = self.sample_item_points(slots.pos.shape[:2])
            slots.timer[:] = 0
        if was_changing or layout.changes is not None:
            density = changing.density_at(self.layout, self.clock)
            if density != self.density:
                changing.set_density(self, *density)
            self.next_change = changing.next_change(layout, self.clock)
        self.reset_worlds(np.ones(self.n_envs, dtype=bool))

    def set_clock(self, t: int) -> bool:
        """Set the world's clock (a resumed run goes on at the decision it stopped at):
        a changing layout stands as it does at t (after a switch, every world starts a
        fresh episode in the new layout). Returns whether the walls changed."""
        if int(t) < 0:
            raise UserError(f"the world's clock counts decisions from 0 (got {t})")
        self.clock = int(t)
        if self.base_layout.changes is None:
            return False
        source = self.layout.source
        changed = changing.follow_clock(self)
        if self.layout.source != source:
            self.reset_worlds(np.ones(self.n_envs, dtype=bool))
        return changed

    def follow_changes(self) -> bool:
        """Apply what the layout says for the clock now, if anything is due (the env calls
        it after each decision, between the episodes' last observations and their resets).
        Returns whether the walls changed."""
        if self.next_change is None or self.clock < self.next_change:
            return False
        return changing.follow_clock(self)

    # ----- placement ---------------------------------------------------------------------
    def sample_item_points(self, shape) -> np.ndarray:
        n = int(np.prod(shape))
        return sample_free(self.rng, self.item_cells, self.layout_res, n).reshape(*shape, 2)

    @property
    def layout_res(self) -> float:
        return self.layout.wall_distance_raster()[2]

    def _place_robots(self, worlds: np.ndarray) -> None:
        """Start the robots of the chosen worlds afresh at random free, non-overlapping
        points with random headings (SPEC section 1), at rest."""
        idx = np.flatnonzero(worlds)
        if len(idx) == 0:
            return
        r, n = self.robots, self.n_robots
        pts = sample_free(self.rng, self.robot_cells, self.layout_res, len(idx) * n).reshape(len(idx), n, 2)
        min_gap = 2 * self.robot_radius
        for _ in range(200):
            d = np.linalg.norm(pts[:, :, None] - pts[:, None, :], axis=-1)
            d[:, np.arange(n), np.arange(n)] = np.inf
            clash = (d < min_gap).any(axis=2)
            clash &= np.cumsum(clash, axis=1) > 1 if n > 1 else clash  # keep the first of a pair
            if not clash.any():
                break
            k = int(clash.sum())
            pts[clash] = sample_free(self.rng, self.robot_cells, self.layout_res, k)
        r.reset(idx)
        r.pos[idx] = pts
        r.angle[idx] = self.rng.uniform(-np.pi, np.pi, size=(len(idx), n))
        self.physics.set_poses(r.pos, r.angle, r.vel)

    def reset_worlds(self, worlds: np.ndarray) -> None:
        """Start a new episode in the chosen worlds: robots re-placed and their episode
        sums cleared; items keep running."""
        self._place_robots(worlds)
        self.t[worlds] = 0

    # ----- one decision ------------------------------------------------------------------
    def step(self, actions: np.ndarray) -> StepEvents:
        cfg, r = self.cfg, self.robots
        frozen = r.frozen_left > 0
        fwd, side, rot, fire = _action_signs(actions)
        fire &= ~frozen
        angvel = cfg.turn_speed * -rot * ~frozen  # rotate right = clockwise = negative angle
        path, headings = self._move(fwd, side, angvel, fire, frozen)

        # Items touched at any moment of the decision: packages are collected, trash is
        # used up (both reappear).
        packages = self._touch(self.packages, path, headings)
        trash_touched = self._touch(self.trash, path, headings)
        trash_cleaned, robots_shot = self._shoot(fire, frozen)

        self._tick_respawns()
        reward = eq1_reward(cfg.rewards, packages, trash_cleaned, robots_shot, trash_touched)

        st = r.stats
        st["reward"] += reward
        st["length"] += 1
        st["packages"] += packages
        st["trash_cleaned"] += trash_cleaned
        st["robots_shot"] += robots_shot
        st["trash_touched"] += trash_touched
        self.t += 1
        self.clock += 1
        done = self.t >= cfg.episode_length
        if self.next_change == self.clock and changing.switch_now(self.base_layout, self.clock):
            done[:] = True  # a new layout from the next decision on: every episode ends here
        episodes = {k: v[done].ravel().copy() for k, v in st.items()}
        return StepEvents(reward, packages, trash_cleaned, robots_shot, trash_touched, done, episodes)

    def _move(self, fwd, side, angvel, fire, frozen) -> tuple[np.ndarray, np.ndarray]:
        """The decision's physics steps (motion.py's MoveAgent on each). Returns where
        every robot was when each step began and where it ended (S+1, E, N, 2), and its
        headings then (S+1, E, N), for the swept touch test."""
        cfg, r = self.cfg, self.robots
        dt, S = cfg.physics_dt, cfg.physics_steps_per_decision
        E, N = self.n_envs, self.n_robots
        path = np.empty((S + 1, E, N, 2))
        headings = np.empty((S + 1, E, N))
        force_scale = cfg.robot_mass / dt  # a velocity change per step, as a force
        pos, angle, vel = r.pos, r.angle, self.physics.velocities()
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
        r.pos, angle, vel = self.physics.poses()
        r.angle = (angle + np.pi) % (2 * np.pi) - np.pi
        path[S], headings[S] = r.pos, r.angle
        if cfg.max_speed is not None:  # as the next step will move
            speed = np.sqrt((vel * vel).sum(-1, keepdims=True))
            vel = vel * np.minimum(1.0, cfg.max_speed / np.maximum(speed, 1e-12))
        r.vel = vel
        return path, headings

    def _shoot(self, firing: np.ndarray, frozen: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The laser's step, once per decision from where the robots ended it: each beam
        acts on the first thing along it. Trash hit is cleaned, a robot hit is frozen
        (unless it already is); the robots frozen as the decision began count one
        decision down. Returns trash cleaned and robots shot per robot (E, N)."""
        cfg, r = self.cfg, self.robots
        half = cfg.robot_size / 2
        beams = laser.Beams.ahead_of(r.pos, r.angle, half, firing, cfg.laser.length, cfg.laser.radius)
        targets = laser.Targets(
            r.pos, half, self.trash.pos, self.trash.active, cfg.item_radius, self.walls, self.layout.thickness / 2
        )
        shot = laser.fire(beams, targets)
        r.laser_on = firing
        r.laser_length = np.where(firing, shot.dist, 0.0)
        trash_cleaned = self._clean(shot)
        robots_shot = (shot.kind == laser.ROBOT).astype(np.float64)
        r.frozen_left[frozen] -= 1
        hit_e, hit_i = np.nonzero(shot.kind == laser.ROBOT)
        victims_e, victims_j = hit_e, shot.target[hit_e, hit_i]
        not_frozen = r.frozen_left[victims_e, victims_j] == 0
        r.frozen_left[victims_e[not_frozen], victims_j[not_frozen]] = cfg.laser.freeze_decisions
        return trash_cleaned, robots_shot

    def _touch(self, slots: ItemSlots, path: np.ndarray, headings: np.ndarray) -> np.ndarray:
        """Items whose circle the robot's square met during the decision are consumed by
        the robot that touched first (the nearer on a tie). Returns the count per robot (E, N)."""
        counts = np.zeros((self.n_envs, self.n_robots))
        if slots.pos.shape[1] == 0:
            return counts
        e, n, k, key = touch.swept_contacts(
            path, headings, slots.pos, slots.active, self.cfg.robot_size / 2, self.cfg.item_radius
        )
        if len(e) == 0:
            return counts
        win = _nearest_per_item(e, k, key)
        np.add.at(counts, (e[win], n[win]), 1.0)
        taken = np.zeros(slots.alive.shape, dtype=bool)
        taken[e[win], k[win]] = True
        self._consume(slots, taken)
        return counts

    def _clean(self, shot: laser.Shot) -> np.ndarray:
        """Trash hit by a beam is cleaned; if two beams hit one trash, the nearer robot
        cleans it. Returns the count per robot (E, N)."""
        counts = np.zeros(shot.kind.shape)
        e_idx, i_idx = np.nonzero(shot.kind == laser.TRASH)
        if len(e_idx) == 0:
            return counts
        t_idx = shot.target[e_idx, i_idx]
        win = _nearest_per_item(e_idx, t_idx, shot.dist[e_idx, i_idx])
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
            slots.pos[taken] = self.respawn_points(slots, taken)

    def _tick_respawns(self) -> None:
        if self.cfg.respawn_delay <= 0:
            return
        for slots in (self.packages, self.trash):
            waiting = slots.alive & (slots.timer > 0)
            if waiting.any():
                slots.timer[waiting] -= self.cfg.decision_dt
                due = waiting & (slots.timer <= 1e-9)
                slots.timer[due] = 0.0
                slots.pos[due] = self.respawn_points(slots, due)

    def respawn_points(self, slots: ItemSlots, due: np.ndarray) -> np.ndarray:
        """Where the items of the slots `due` reappear (items.py says from which stream)."""
        if self.respawn_seed is None:
            return self.sample_item_points((int(due.sum()),))
        return slot_stream_points(self.respawn_seed, slots, due, self.item_cells, self.layout_res)

    # ----- looking ----------------------------------------------------------------------
    def snapshot(self, e: int = 0) -> dict:
        """SPEC section 9: the state of world e as numpy arrays; never changes the world."""
        r = self.robots
        return {
            "robots": r.pos[e].copy(),
            "headings": r.angle[e].copy(),
            "frozen": (r.frozen_left[e] > 0).copy(),
            "lasers": r.laser_on[e].copy(),
            "laser_lengths": r.laser_length[e].copy(),
            "packages": self.packages.pos[e][self.packages.active[e]].copy(),
            "trash": self.trash.pos[e][self.trash.active[e]].copy(),
            "walls": self.walls.copy(),
            # a changing layout's doors, for the painters: each door's segment and whether
            # it is closed now (a closed one is also among `walls`); (0, 2, 2) and (0,) if none
            "doors": self.layout.doors.copy(),
            "doors_closed": self.layout.doors_closed,
            "step": int(self.t[e]),
        }
