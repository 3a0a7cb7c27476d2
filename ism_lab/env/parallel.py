"""PettingZoo `ParallelEnv` over one world of a `BatchEnv`.

    from ism_lab.env import parallel_env
    env = parallel_env(layout="office", n_robots=5, mode="shared", seed=0)
    observations, infos = env.reset()
    observations, rewards, terminations, truncations, infos = env.step(actions)

    from ism_lab.env.parallel import env as aec_env    # PettingZoo's AEC API, the same world
    env = parallel_env(render_mode="rgb_array")           # env.render(): the decision's picture

Agents are `robot_0` ... `robot_{N-1}`; an episode ends by truncation after
`episode_length` decisions. `reset(options={"n_robots": k})` changes the team size.

Every mode of `ism_lab.methods` works here. In mode `mappo` an observation is the local
one followed by ISM-Global, the part only a critic reads (`observation_layout` says where
it starts; `state()` is the same matrix). In mode `commnet` each robot's info holds
`hears`, bool (N,): whose messages reach it in this decision over the network `comm`
(`ism_lab/ism/relay.py`), what a CommNet policy's second layer averages over.
"""

from __future__ import annotations

import numpy as np
from gymnasium import spaces
from pettingzoo import AECEnv, ParallelEnv
from pettingzoo.utils.conversions import parallel_to_aec

from ism_lab.config import CommConfig, ISMConfig, WorldConfig, load_experiment
from ism_lab.env.batch import ACTION_NVEC, OWN_STATE, BatchEnv
from ism_lab.env.render import RENDER_FPS, RENDER_MODES, FloorRenderer, check_render_mode
from ism_lab.errors import UserError


class IsmParallelEnv(ParallelEnv):
    metadata = {"name": "ism_lab_v0", "render_modes": list(RENDER_MODES), "render_fps": RENDER_FPS}

    def __init__(
        self,
        world: WorldConfig,
        ism: ISMConfig,
        layout="open",
        n_robots: int = 4,
        mode: str = "shared",
        seed: int | None = None,
        comm: CommConfig | None = None,
        render_mode: str | None = None,
    ):
        self._world_cfg, self._ism_cfg, self._comm = world, ism, comm
        self._layout, self._mode = layout, mode
        self._n_robots = n_robots
        self._seed = 0 if seed is None else seed
        self._renderer = FloorRenderer(render_mode)
        self.render_mode = render_mode
        self._env = BatchEnv(
            world, ism, layout=layout, mode=mode, n_envs=1, n_robots=n_robots, seed=self._seed, comm=comm
        )
        self._episode = 0  # episodes begun, for the picture's caption
        self._unplayed = False  # the world stands at the start of episode _episode
        self._set_agents(n_robots)
        self._make_spaces()
        self.agents: list[str] = []

    def _set_agents(self, n: int) -> None:
        self.possible_agents = [f"robot_{i}" for i in range(n)]
        self._index = {a: i for i, a in enumerate(self.possible_agents)}

    def _make_spaces(self) -> None:
        """Every robot's spaces, the same objects each call (the observation's size does
        not depend on the team, so they outlive a change of team size)."""
        env = self._env
        low = np.zeros(env.obs_dim, dtype=np.float32)
        high = np.full(env.obs_dim, np.inf, dtype=np.float32)
        own = slice(env.grid_size, env.grid_size + len(OWN_STATE))
        low[own], high[own] = -np.inf, np.inf
        self._observation_space = spaces.Box(low=low, high=high, dtype=np.float32)
        self._action_space = spaces.MultiDiscrete(ACTION_NVEC)

    def observation_space(self, agent):
        return self._observation_space

    def action_space(self, agent):
        return self._action_space

    def reset(self, seed=None, options=None):
        n = int((options or {}).get("n_robots", self._env.n_robots))
        if seed is not None:
            self._seed = seed
            self._env = BatchEnv(
                self._world_cfg,
                self._ism_cfg,
                layout=self._layout,
                mode=self._mode,
                comm=self._comm,
                n_envs=1,
                n_robots=n,
                seed=seed,
            )
            obs = self._env.observe()
        elif n != self._env.n_robots:
            obs = self._env.set_team_size(n)
        else:
            obs = self._env.reset()
        self._set_agents(self._env.n_robots)
        self.agents = list(self.possible_agents)
        self._episode += 0 if self._unplayed else 1
        self._unplayed = True
        return self._obs_dict(obs), self._infos(self.agents)

    def _infos(self, agents, links=None) -> dict:
        links = self._env.links if links is None else links
        if links is None:
            return {a: {} for a in agents}
        return {a: {"hears": links[0, self._index[a]].copy()} for a in agents}

    def _obs_dict(self, obs):
        return {a: obs[0, self._index[a]] for a in self.agents}

    def step(self, actions):
        if not self.agents:
            raise UserError("step() called after the episode ended; call reset() first")
        missing = [a for a in self.agents if a not in actions]
        if missing:
            raise UserError(f"no action for {', '.join(missing)}")
        batch = np.zeros((1, len(self.agents), len(ACTION_NVEC)), dtype=np.int64)
        for a in self.agents:
            batch[0, self._index[a]] = (
                np.asarray(actions[a]).reshape(-1)[: len(ACTION_NVEC)]
                if np.asarray(actions[a]).size == len(ACTION_NVEC)
                else self._bad_action(a, actions[a])
            )
        obs, rew, done, info = self._env.step(batch)
        agents = list(self.agents)
        rewards = {a: float(rew[0, self._index[a]]) for a in agents}
        terminations = {a: False for a in agents}
        truncations = {a: bool(done[0]) for a in agents}
        infos = self._infos(agents)
        if done[0]:
            obs = info["final_obs"]  # the episode's last observation, not the next one's first
            infos = self._infos(agents, info.get("final_links"))
            self.agents = []
            self._episode += 1  # BatchEnv has begun the next one (a picture now shows its start)
        self._unplayed = bool(done[0])
        observations = {a: obs[0, self._index[a]] for a in agents}
        return observations, rewards, terminations, truncations, infos

    def _bad_action(self, agent, action):
        raise UserError(
            f"action for {agent} must have {len(ACTION_NVEC)} entries {ACTION_NVEC.tolist()}, "
            f"got {np.asarray(action).tolist()}"
        )

    def snapshot(self) -> dict:
        return self._env.snapshot(0)

    def state(self):
        return self._env.ism("global")[0]

    def render(self):
        """The current decision as a picture (render_mode="rgb_array"), or shown on the
        screen ("human"); ism_lab/env/render.py."""
        return self._renderer.render(self._env, 0, max(self._episode, 1))

    def close(self):
        self._renderer.close()


def parallel_env(
    layout: str = "open",
    n_robots: int = 4,
    mode: str = "shared",
    seed: int | None = 0,
    config: str | None = None,
    render_mode: str | None = None,
    **world_overrides,
) -> IsmParallelEnv:
    """Make the PettingZoo env. `config` is an experiment YAML (default: the default
    experiment); keyword arguments override its `world` section (e.g. n_packages=30).
    Its `comm` section is the network of ISM-Shared. `render_mode`: None, "rgb_array" or
    "human" (ism_lab/env/render.py)."""
    check_render_mode(render_mode)
    cfg = load_experiment(config, {f"world.{k}": v for k, v in world_overrides.items()})
    return IsmParallelEnv(
        cfg.world,
        cfg.ism,
        layout=layout,
        n_robots=n_robots,
        mode=mode,
        seed=seed,
        comm=cfg.comm,
        render_mode=render_mode,
    )


def env(**kwargs) -> AECEnv:
    """The same env as PettingZoo's AEC (agent by agent) API, PettingZoo's own conversion
    of `parallel_env(**kwargs)` (the robots still act together: the decision is taken
    once every robot has chosen). Takes `parallel_env`'s arguments, render_mode included."""
    return parallel_to_aec(parallel_env(**kwargs))
