"""The world on screen: one `BatchEnv` world (separate from every training batch) run
by the latest policy of the selected mode. Only the dashboard loop thread touches it.

Its robots act with the policy each trainer last sent (weights copied into a local
network), so the picture shows what the mode has learned so far, at watch speed. A world
made `for_player` is run by that player instead (a catalog policy: the Runs tab's
"Play"), in the player's own experiment.
"""

from __future__ import annotations

import numpy as np
import torch

from ism_lab.env import BatchEnv, observation_layout
from ism_lab.rl.evaluate import TrainedPolicy
from ism_lab.rl.networks import Policy, make_network, network_from_spec


def hub_view(env) -> dict | None:
    """What the hub of ISM-Shared holds now in world 0 of `env`, for the ISM panel; None
    when there is no hub (another mode, or a perfect network: then ISM-Shared is
    Algorithm 1 on the snapshot). matrix (L, d, d) in `layers` order; ages (d, d) in
    decisions, inf where no held upload covered the cell."""
    hub = env.hub
    if hub is None:
        return None
    return {
        "matrix": np.array(env.ism("shared")[0]),
        "layers": list(env.ism_cfg.layers),
        "ages": hub.ages(0),
        "held": int(hub.valid[0].sum()),
        "robots": env.n_robots,
        "comm": env.comm.model_dump(mode="json"),
    }


class LiveWorld:
    def __init__(self, exp_cfg, layout: str, mode: str, n_robots: int, seed: int, player=None) -> None:
        """`player`: a `theatre.players.Player` whose `act` drives the robots instead of
        the trainers' weights (its own experiment is `exp_cfg`)."""
        # A 4 x 808 forward pass gains nothing from threads, and a second intra-op
        # thread would only contend with the trainer processes for the cores.
        torch.set_num_threads(1)
        self.cfg = exp_cfg
        self.env = BatchEnv(
            exp_cfg.world,
            exp_cfg.ism,
            layout=layout,
            mode=mode,
            n_envs=1,
            n_robots=n_robots,
            seed=seed,
            comm=exp_cfg.comm,
        )
        self.layout_name = layout
        self.player = player
        if player is not None:
            player.check_fits(self.env)  # UserError before anything is shown
        self.obs = self.env.reset()
        self.nets: dict[str, Policy] = {}
        self._policies: dict[str, TrainedPolicy] = {}  # each mode's network as a sampling policy
        self.weights_step: dict[str, int] = {}
        self.decisions = 0
        self.episodes = 0  # episodes finished since this world was made
        self._before: dict | None = None  # for `view`; dropped by every edit (no glide across one)

    @classmethod
    def for_player(cls, player, n_robots: int | None = None, seed: int = 0) -> LiveWorld:
        """A world of the player's own experiment (layout, mode, world, ISM, network to the
        hub), with `n_robots` (default: its own team), run by the player."""
        c = player.cfg
        return cls(c, c.layout, c.mode, int(n_robots or c.world.n_robots), seed, player=player)

    @property
    def mode(self) -> str:
        return self.env.mode

    @property
    def n_robots(self) -> int:
        return self.env.n_robots

    @property
    def thickness(self) -> float:
        return float(self.env.layout.thickness)

    @property
    def occlusion(self) -> bool:
        return bool(self.env.world_cfg.sensing.occlusion)

    def offline_mask(self) -> np.ndarray:
        return self.env.offline_mask()

    def hub_view(self) -> dict | None:
        """What the hub of ISM-Shared holds now, for the ISM panel (see `hub_view`)."""
        return hub_view(self.env)

    # -- policies ----------------------------------------------------------------------
    def _net(self, mode: str) -> Policy:
        """The mode's network; a fresh (untrained) one until its trainer sends weights."""
        if mode not in self.nets:
            layout = observation_layout(self.env.world_cfg, self.env.ism_cfg, mode)
            self.nets[mode] = make_network(self.cfg.ppo, layout, self.env.action_nvec, mode).eval()
        return self.nets[mode]

    def load_weights(self, mode: str, spec: dict, state: dict, step: int) -> None:
        net = self.nets.get(mode)
        if net is None or net.spec() != spec:
            net = network_from_spec(spec).eval()
            self.nets[mode] = net
        net.load_state_dict({k: torch.as_tensor(v) for k, v in state.items()})
        self.weights_step[mode] = int(step)

    def _policy(self, mode: str) -> TrainedPolicy:
        """The mode's network as a policy that samples (rl.evaluate, as the theatre's players
        act); made anew when new weights brought a network of another shape."""
        net = self._net(mode)  # outside inference mode: weights load into it later
        policy = self._policies.get(mode)
        if policy is None or policy.net is not net:
            policy = self._policies[mode] = TrainedPolicy(net, deterministic=False, name=f"training {mode}")
        return policy

    # -- running -------------------------------------------------------------------------
    def step(self, decisions: int, after=None) -> None:
        """Take `decisions` decisions; `after(actions, rewards, done, info)`, if given, is
        called after each (the recorder)."""
        # a catalog policy, or the trainers' latest weights (the policy alone: MAPPO's
        # critic is not needed to act; CommNet acts with who hears whom)
        act = self.player.act if self.player is not None else self._policy(self.mode)
        with torch.inference_mode():
            for k in range(decisions):
                if k == decisions - 1:
                    self._before = self.env.snapshot(0)  # the state the last decision started from
                actions = act(self.obs, self.env.links)
                self.obs, rewards, done, info = self.env.step(actions)
                self.decisions += 1
                self.episodes += int(done[0])
                if after is not None:
                    after(actions, rewards, done, info)

    def snapshot(self) -> dict:
        return self.env.snapshot(0)

    def view(self, alpha: float) -> dict:
        """The snapshot to draw, `alpha` (0..1) of the way from the state before the last
        decision to the current one. The world moves in 0.1 s decisions, i.e. 10 times a
        second at real time; gliding the robots between them is what makes a 30 Hz scene
        smooth (at the price of showing the world one decision late)."""
        snap = self.env.snapshot(0)
        before = self._before
        if before is None or len(before["robots"]) != len(snap["robots"]):
            return snap
        a = float(np.clip(alpha, 0.0, 1.0))
        move = snap["robots"] - before["robots"]
        jump = np.linalg.norm(move, axis=1) > 5.0  # re-placed at an episode start: no glide
        turn = (snap["headings"] - before["headings"] + np.pi) % (2 * np.pi) - np.pi
        robots = np.where(jump[:, None], snap["robots"], before["robots"] + a * move)
        headings = np.where(jump, snap["headings"], before["headings"] + a * turn)
        return {**snap, "robots": robots, "headings": headings}

    # -- live changes (each raises UserError on a bad request) ----------------------------
    def set_mode(self, mode: str) -> None:
        """Same world, other policy: a mode only changes what the robots observe (the ISM
        part of the observation), so the running world moves into an env of the new mode."""
        if mode == self.mode:
            return
        # the running env's world config and network: they carry the live changes
        env = BatchEnv(
            self.env.world_cfg,
            self.cfg.ism,
            layout=self.env.layout,
            mode=mode,
            n_envs=1,
            n_robots=self.n_robots,
            seed=self.env.seed,
            comm=self.env.comm,
        )
        env.world = self.env.world  # keep robots, items and clock where they are
        self.env = env
        self.obs = env.observe()
        self._before = None

    def set_team_size(self, n: int) -> None:
        self.obs = self.env.set_team_size(n)
        self._before = None

    def set_layout(self, layout: str) -> None:
        self.obs = self.env.set_layout(layout)
        self.layout_name = layout
        self._before = None

    def set_comm(self, comm) -> None:
        """A new network (the hub restarts); raises UserError, changing nothing, for an
        offline robot the live world lacks."""
        self.obs = self.env.set_comm(comm)

    def set_occlusion(self, on: bool) -> None:
        self.obs = self.env.set_occlusion(on)

    def follow(self, before, after) -> None:
        """The training setting went from `before` to `after` (`state.TrainingSetting`s: a
        change landed in the mode on screen's training worlds, or another mode came on
        screen): the live world makes the same change. What the two agree on it keeps as
        it is, a robot placed in the live world alone included."""
        from ism_lab.config import CommConfig

        if after.layout != before.layout and after.layout != self.layout_name:
            self.set_layout(after.layout)
        if after.team_size != before.team_size and after.team_size != self.n_robots:
            fits, left = self.env.comm.for_team(after.team_size)  # robots that leave take their offline marks
            if left:
                self.set_comm(fits)
            self.set_team_size(after.team_size)
        if after.comm != before.comm:
            self.set_comm(CommConfig(**after.comm).for_team(self.n_robots)[0])
        if after.occlusion != before.occlusion:
            self.set_occlusion(after.occlusion)

    def reset(self, seed: int) -> None:
        self.obs = self.env.reset(seed=seed)
        self._before = None

    def place(self, kind: str, xy) -> None:
        if kind == "robot":
            self.env.add_robot(0, xy, heading=float(np.random.uniform(-np.pi, np.pi)))
        else:
            self.env.place_item(0, kind, xy)
        self.obs = self.env.observe()
        self._before = None

    def nearest(self, xy):
        return self.env.nearest(0, xy)

    def remove_nearest(self, xy):
        removed = self.env.remove_nearest(0, xy)
        self.obs = self.env.observe()
        self._before = None
        return removed

    def respawn_items(self) -> None:
        self.env.respawn_items(0)
        self.obs = self.env.observe()
