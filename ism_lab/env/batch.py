"""`BatchEnv`: E worlds x N robots, arrays in and arrays out, auto-reset, seeded.

The observation of a robot is its local grid and own state (`ism/sensing.py`) and, in the
modes whose method has a matrix (`ism_lab/methods.py`: `global`, `shared`, and `mappo`, where
only the critic reads it), the ISM the hub sends to every robot (`ism/matrix.py`). In
`shared` mode over an imperfect network (`comm`), the matrix comes through `ism/hub.py`,
and each robot acts on the last one it received. In `commnet` mode the env also says,
every decision, whose learned messages reach whom (`links`, drawn by `ism/relay.py` over
the same `comm`).
"""

from __future__ import annotations

import numpy as np

from ism_lab.config import CommConfig, ISMConfig, WorldConfig
from ism_lab.env import batch_edits
from ism_lab.errors import UserError
from ism_lab.ism.hub import Hub
from ism_lab.ism.relay import Relay
from ism_lab.ism import count_layers, shared_item_masks
from ism_lab.layouts import Layout, load_layout
from ism_lab.ism.sensing import CHANNELS, LocalGridSensor
from ism_lab.methods import method
from ism_lab.world import BatchWorld, editing

ACTION_NVEC = np.array([3, 3, 3, 2], dtype=np.int64)
OWN_STATE = ("vel_forward", "vel_left", "frozen", "laser", "x", "y", "sin_heading", "cos_heading")


def observation_layout(world_cfg: WorldConfig, ism_cfg: ISMConfig, mode: str) -> dict:
    """How a robot's observation vector is laid out: the local grid (channels, cells,
    cells), the own state's length, then the ISM (layers, d, d) or None where the policy
    reads none. In mode `mappo` the matrix is there for the critic alone: `ism` is None
    and `critic_ism` holds its shape (the key exists only then). The cnn encoder reads
    the images back out of the flat vector with it."""
    cells = world_cfg.sensing.cells
    m = method(mode)
    shape = [len(ism_cfg.layers), ism_cfg.grid, ism_cfg.grid] if m.ism is not None else None
    layout = {"grid": [len(CHANNELS), cells, cells], "own": len(OWN_STATE), "ism": shape if m.actor_reads_ism else None}
    if shape is not None and not m.actor_reads_ism:
        layout["critic_ism"] = shape
    return layout


def observation_size(layout: dict) -> int:
    """The length of the observation vector `layout` describes (the critic's ISM included)."""
    images = [layout.get("ism"), layout.get("critic_ism")]
    return int(np.prod(layout["grid"])) + int(layout["own"]) + sum(int(np.prod(s)) for s in images if s)


def check_mode(mode: str) -> str:
    return method(mode).name


class BatchEnv:
    action_nvec = ACTION_NVEC

    def __init__(
        self,
        world_cfg: WorldConfig,
        ism_cfg: ISMConfig,
        layout: str | Layout = "open",
        mode: str = "shared",
        n_envs: int = 1,
        n_robots: int | None = None,
        seed: int = 0,
        comm: CommConfig | None = None,
        respawn_seed: int | None = None,
    ):
        self.world_cfg, self.ism_cfg = world_cfg, ism_cfg
        self.comm = comm or CommConfig()
        self.mode = check_mode(mode)
        self.method = method(mode)
        self.layout = layout if isinstance(layout, Layout) else load_layout(layout, world_cfg.floor)
        self.n_envs = n_envs
        self.seed = seed
        self.respawn_seed = respawn_seed  # items respawn from their slots' own streams (the arena)
        self.world = BatchWorld(
            world_cfg, self.layout, n_envs, n_robots or world_cfg.n_robots, seed, respawn_seed=respawn_seed
        )
        self.layout = self.world.layout  # the walls as they stand now (a changing layout moves on)
        self._make_sensor()
        self.grid_size = self.sensor.size_flat
        self.ism_size = len(ism_cfg.layers) * ism_cfg.grid**2 if self.method.ism is not None else 0
        self.obs_layout = observation_layout(world_cfg, ism_cfg, self.mode)
        self.obs_dim = observation_size(self.obs_layout)  # grid, own state, then the ISM where there is one
        self.hub: Hub | None = None
        self.relay: Relay | None = None
        self.links: np.ndarray | None = None  # commnet: (E, N, N) bool, who hears whom this decision
        self.seen: dict[str, np.ndarray] | None = None  # what each robot observed at the last look (observe)
        self._make_hub()

    def _make_sensor(self) -> None:
        s = self.world_cfg.sensing
        self.sensor = LocalGridSensor(
            s.size,
            s.cell,
            self.layout.wall_distance_raster(),
            self.layout.thickness,
            walls=self.layout.walls if s.occlusion else None,
        )

    def _make_hub(self) -> None:
        """A fresh hub when ISM-Shared runs over an imperfect network (none otherwise: the
        perfect network's matrix is computed directly, the same numbers); in commnet mode,
        a fresh relay of the messages."""
        self.comm.check_team(self.n_robots)
        if self.method.messages:
            seed = int(np.random.SeedSequence([self.seed, 0x4D53_4753]).generate_state(1)[0])
            self.relay = Relay(self.comm, self.n_envs, self.n_robots, seed=seed)
        if self.method.ism != "shared" or self.comm.perfect:
            self.hub = None
            return
        w = self.world
        seed = int(np.random.SeedSequence([self.seed, 0x4855_4221]).generate_state(1)[0])
        self.hub = Hub(
            self.comm,
            self.ism_cfg,
            self.world_cfg.floor,
            self.world_cfg.sensing.size,
            self.n_envs,
            self.n_robots,
            w.packages.pos.shape[1],
            w.trash.pos.shape[1],
            seed=seed,
        )

    def _follow_walls(self) -> None:
        """The world's walls changed (a door, a moving wall, a switch): the sensors read
        the new ones; after a switch to another floor plan the hub starts afresh."""
        switched = self.world.layout.source != self.layout.source
        self.layout = self.world.layout
        self._make_sensor()
        if switched:
            self._make_hub()

    @property
    def clock(self) -> int:
        """Decisions of these worlds since they were built: the time of a changing layout."""
        return self.world.clock

    def set_clock(self, t: int) -> None:
        """The worlds' clock at t decisions (a resumed run's, a rebuilt team's): a changing
        layout stands as it does then. The robots look again with the next `reset`, `step`
        or `observe` (a fixed layout changes nothing, so nothing random is drawn here)."""
        if self.world.set_clock(t):
            self._follow_walls()

    def set_occlusion(self, on: bool) -> np.ndarray:
        """Walls block the view from now on (or stop blocking it): a live change."""
        sensing = self.world_cfg.sensing.model_copy(update={"occlusion": bool(on)})
        self.world_cfg = self.world_cfg.model_copy(update={"sensing": sensing})
        self.world.cfg = self.world_cfg
        self._make_sensor()
        return self.observe()

    def set_comm(self, comm: CommConfig) -> np.ndarray:
        """A new network model for the running worlds (a live change): the hub starts
        afresh. Refused, with nothing changed, if it names a robot the team lacks."""
        comm.check_team(self.n_robots)
        self.comm = comm
        self._make_hub()
        return self.observe(tick=True)

    @property
    def n_robots(self) -> int:
        return self.world.n_robots

    def offline_mask(self) -> np.ndarray:
        """(n_robots,) bool: the robots the network marks offline (silent to the hub)."""
        mask = np.zeros(self.n_robots, dtype=bool)
        mask[[i for i in self.comm.offline if i < self.n_robots]] = True
        return mask

    # ----- the API ----------------------------------------------------------------------
    def reset(self, seed: int | None = None) -> np.ndarray:
        if seed is not None:
            self.seed = seed
            self.world = BatchWorld(
                self.world_cfg, self.world.base_layout, self.n_envs, self.n_robots, seed, respawn_seed=self.respawn_seed
            )
            self.layout = self.world.layout
            self._make_sensor()
        else:
            self.world.reset_worlds(np.ones(self.n_envs, dtype=bool))
        self._make_hub()
        return self.observe(tick=True)

    def step(self, actions):
        actions = self.check_actions(actions)
        ev = self.world.step(actions)
        info = {
            "episodes": ev.episodes,
            "packages": ev.packages,
            "trash_cleaned": ev.trash_cleaned,
            "robots_shot": ev.robots_shot,
            "trash_touched": ev.trash_touched,
        }
        ended = ev.done.any()
        if ended:
            # Auto-reset: keep the last observation of each ended episode (for bootstrapping
            # a truncated episode), then start the next one. (With a hub, that observation
            # holds the matrices of the decision before: the hub takes this decision's
            # uploads once, below, after the reset.)
            info["final_obs"] = self.observe()[ev.done]
            if self.links is not None:  # and who heard whom in it
                info["final_links"] = self.links[ev.done]
        if self.world.next_change is not None and self.world.follow_changes():
            self._follow_walls()  # the layout changed: from this decision on, robots sense it
        if ended:
            self.world.reset_worlds(ev.done)
        return self.observe(tick=True), ev.reward, ev.done, info

    def check_actions(self, actions) -> np.ndarray:
        a = np.asarray(actions)
        shape = (self.n_envs, self.n_robots, len(ACTION_NVEC))
        if a.shape != shape:
            raise UserError(f"actions must have shape {shape} (worlds, robots, branches), got {a.shape}")
        if a.dtype.kind not in "iu":
            if a.dtype.kind == "f" and np.all(np.isfinite(a)) and np.all(a == np.round(a)):
                a = a.astype(np.int64)
            else:
                raise UserError(f"actions must be integers, got dtype {a.dtype}")
        if a.min(initial=0) < 0 or np.any(a >= ACTION_NVEC):
            bad = np.argwhere((a < 0) | (a >= ACTION_NVEC))[0]
            raise UserError(
                f"action value {int(a[tuple(bad)])} at {tuple(int(i) for i in bad)} is out of "
                f"range; branch sizes are {ACTION_NVEC.tolist()} (values 0..size-1)"
            )
        return a

    # ----- observation ------------------------------------------------------------------
    def observe(self, tick: bool = False) -> np.ndarray:
        """Every robot's observation of the worlds as they are (E, N, obs_dim). `tick`: this
        is a new decision's observation, so a hub takes this decision's uploads first (the
        env's own reset and step do that; looking again, e.g. after a live edit, does not)."""
        w = self.world
        E, N = self.n_envs, self.n_robots
        frozen = w.frozen_left > 0
        obs = np.empty((E, N, self.obs_dim), dtype=np.float32)
        _, seen_p, seen_t = self.sensor.grid(
            w.pos,
            w.angle,
            frozen,
            w.packages.pos,
            w.packages.active,
            w.trash.pos,
            w.trash.active,
            out=obs[..., : self.grid_size],
        )
        self.seen = {"packages": seen_p, "trash": seen_t}  # (E, N, K): what each robot observes now
        own = obs[..., self.grid_size : self.grid_size + len(OWN_STATE)]
        c, s = np.cos(w.angle), np.sin(w.angle)
        vmax = self.world_cfg.top_speed
        own[..., 0] = (w.vel[..., 0] * c + w.vel[..., 1] * s) / vmax
        own[..., 1] = (-w.vel[..., 0] * s + w.vel[..., 1] * c) / vmax
        own[..., 2] = frozen
        own[..., 3] = w.laser_on
        own[..., 4:6] = w.pos / (self.world_cfg.floor / 2)
        own[..., 6] = s
        own[..., 7] = c
        if self.hub is not None:
            if tick:
                self._tick_hub(seen_p, seen_t)
            obs[..., self.grid_size + len(OWN_STATE) :] = self._as_seen(self.hub.received).reshape(E, N, -1)
        elif self.method.ism is not None:
            ism = self.ism(self.method.ism, seen_p, seen_t)
            obs[..., self.grid_size + len(OWN_STATE) :] = self._as_seen(ism).reshape(E, 1, -1)
        if self.relay is not None and (tick or self.links is None or self.links.shape[1:] != (N, N)):
            self.links = self.relay.tick()
        return obs

    def _as_seen(self, counts: np.ndarray) -> np.ndarray:
        """The matrix as the robots get it: min(counts * ism.scale, ism.clip)."""
        c = self.ism_cfg
        if c.scale != 1.0:
            counts = counts * np.float32(c.scale)
        if c.clip is not None:
            counts = np.minimum(counts, np.float32(c.clip))
        return counts

    def _tick_hub(self, seen_p, seen_t) -> None:
        assert self.hub is not None, "called only where ISM-Shared runs over an imperfect network"
        w = self.world
        if self.hub.kinds != {"packages": w.packages.pos.shape[1], "trash": w.trash.pos.shape[1]}:
            self._make_hub()  # the dashboard added item slots: a hub sized for them
        self.hub.tick(
            w.pos, w.angle, {"packages": seen_p, "trash": seen_t}, {"packages": w.packages.pos, "trash": w.trash.pos}
        )

    def ism(self, mode: str, seen_p=None, seen_t=None) -> np.ndarray:
        """The hub's matrix for every world (E, L, d, d), `global` or `shared` (over an
        imperfect network: what the hub holds now)."""
        if mode == "shared" and self.hub is not None:
            return self.hub.matrix
        w = self.world
        pk, tr = w.packages, w.trash
        if mode == "shared":
            if seen_p is None:
                _, seen_p, seen_t = self.sensor.grid(
                    w.pos, w.angle, w.frozen_left > 0, pk.pos, pk.active, tr.pos, tr.active
                )
            pk_mask, tr_mask = shared_item_masks(seen_p), shared_item_masks(seen_t)
        else:
            pk_mask, tr_mask = pk.active, tr.active
        by_name = {"robots": (w.pos, None), "packages": (pk.pos, pk_mask), "trash": (tr.pos, tr_mask)}
        layers = [by_name[name] for name in self.ism_cfg.layers]
        return count_layers(layers, self.n_envs, self.world_cfg.floor, self.ism_cfg.grid)

    # ----- looking and live editing ------------------------------------------------------
    def snapshot(self, e: int = 0) -> dict:
        return self.world.snapshot(e)

    def set_team_size(self, n: int) -> np.ndarray:
        self.comm.check_team(int(n))
        self.world.set_team_size(int(n))
        self._make_hub()
        return self.observe(tick=True)

    def set_layout(self, layout: str | Layout) -> np.ndarray:
        self.world.set_layout(layout if isinstance(layout, Layout) else load_layout(layout, self.world_cfg.floor))
        self.layout = self.world.layout  # a changing layout as it stands at the world's clock
        self._make_sensor()
        self._make_hub()
        return self.observe(tick=True)

    def add_robot(self, e: int, xy, heading: float = 0.0) -> int:
        i = editing.add_robot(self.world, e, xy, heading)
        self._make_hub()
        return i

    def remove_robot(self, e: int, index: int) -> None:
        editing.remove_robot(self.world, e, index)
        self._robot_left(index)

    def place_robot(self, e: int, i: int, xy, heading: float = 0.0) -> None:
        editing.place_robot(self.world, e, i, xy, heading)

    def place_item(self, e: int, kind: str, xy) -> int:
        return editing.place_item(self.world, e, kind, xy)

    def nearest(self, e: int, xy):
        """(kind, index) of what `remove_nearest` would remove, changing nothing."""
        return editing.nearest(self.world, e, xy)

    def remove_nearest(self, e: int, xy):
        removed = editing.remove_nearest(self.world, e, xy)
        if removed is not None and removed[0] == "robot":
            self._robot_left(removed[1])
        return removed

    def _robot_left(self, index: int) -> None:
        """Robot `index` is gone and the ones after it moved down one place: their offline
        marks move with them (the removed robot's leaves with it), and the hub restarts for
        the smaller team (its arrays are per robot)."""
        self.comm = self.comm.without_robot(index)
        self._make_hub()

    def respawn_items(self, e: int) -> None:
        editing.respawn_items(self.world, e)

    # the same edits over the whole batch (batch_edits.py: what lands where, what is skipped)
    def place_everywhere(self, kind: str, xy) -> batch_edits.Landed:
        return batch_edits.place_item_everywhere(self, kind, xy)

    def place_robot_everywhere(self, index: int, xy) -> batch_edits.Landed:
        return batch_edits.place_robot_everywhere(self, index, xy)

    def remove_nearest_everywhere(self, kind: str, xy) -> batch_edits.Landed:
        return batch_edits.remove_nearest_everywhere(self, kind, xy)

    def respawn_everywhere(self) -> batch_edits.Landed:
        return batch_edits.respawn_everywhere(self)

    def help_idle_everywhere(self, kind: str = "package", distance: float | None = None) -> batch_edits.Landed:
        return batch_edits.help_idle_everywhere(self, kind, distance)
