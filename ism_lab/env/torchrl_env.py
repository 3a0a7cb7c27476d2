"""`IsmLabEnv`: `BatchEnv` as a TorchRL environment (native and batched: one `EnvBase`
over all E worlds, no per-world wrapper), the environment the BenchMARL task builds
(`ism_lab/integrations/benchmarl_task.py`). Needs the optional extra:
pip install -e ".[benchmarl]".

    batch_size [E]
    ("robots", "observation")  float32 [E, N, obs_dim]    each robot's observation (BatchEnv's)
    ("robots", "action")       int64 [E, N]               Categorical(54): the joint action of the
                                                          four branches (actions="joint", the default),
                               int64 [E, N, 4]            or MultiCategorical([3, 3, 3, 2]) (actions="branches")
    ("robots", "reward")       float32 [E, N, 1]          Eq. 1, per robot
    "done", "truncated"        bool [E, 1]                the episode hit its time limit
    "terminated"               bool [E, 1]                always False: episodes end only by the time limit
    "state" (optional)         float32 [E, S]             a team state for a centralised critic (state=...)

The joint action `j` is the row-major index over the branches (move, strafe, rotate,
laser) = ACTION_NVEC: `j = ((move * 3 + strafe) * 3 + rotate) * 2 + laser`;
`JOINT_TO_BRANCHES[j]` decodes it. BenchMARL's MAPPO (and its other discrete-action
algorithms) takes one categorical per agent, hence the default.

Auto-reset: `BatchEnv` resets an ended world inside its `step`. TorchRL wants the last
observation of the episode in "next" (to bootstrap the truncated return) and a separate
`reset` with "_reset" for the ended worlds. So `_step` returns `info["final_obs"]` for
the ended worlds and keeps the first observation of their next episode, which the
following partial `_reset` hands back without touching the worlds again.

`render()` draws world 0's current decision (any world with `world=`), the picture of
the PettingZoo env's render_mode="rgb_array".

The mode is the caller's (`BatchEnv`'s `mode`): any mode BatchEnv knows works here, and a
mode with its own critic state can hand it in through `state=` (a function of the
observations, so that it is defined for the final observation of an ended episode too).
"""

from __future__ import annotations

from typing import Callable

import numpy as np
import torch
from tensordict import TensorDict, TensorDictBase
from torchrl.data import Categorical, Composite, MultiCategorical, Unbounded
from torchrl.envs import EnvBase

from ism_lab.env.batch import ACTION_NVEC, OWN_STATE, BatchEnv
from ism_lab.env.render import FloorRenderer
from ism_lab.errors import UserError

GROUP = "robots"
N_JOINT = int(np.prod(ACTION_NVEC))  # 3 x 3 x 3 x 2 = 54
# row j: the branch values of joint action j (row-major over ACTION_NVEC)
JOINT_TO_BRANCHES = np.stack(np.unravel_index(np.arange(N_JOINT), tuple(ACTION_NVEC)), axis=-1).astype(np.int64)
ACTIONS = ("joint", "branches")
StateFn = Callable[[np.ndarray], np.ndarray]


def team_state(env: BatchEnv) -> StateFn:
    """A compact team state for a centralised critic: every robot's own state (velocity,
    frozen, laser, position, heading: 8 values each) and, in a mode with an ISM, robot 0's
    matrix (3 x 10 x 10; in `global` mode and ISM-Shared over a perfect network every robot
    receives the same one). 8 N + 300 values, against N x 808 for all observations."""
    g, own = env.grid_size, len(OWN_STATE)

    def state(obs: np.ndarray) -> np.ndarray:
        parts = [obs[:, :, g : g + own].reshape(len(obs), -1)]
        if env.ism_size:
            parts.append(obs[:, 0, g + own :])
        return np.concatenate(parts, axis=1)

    return state


STATES = {"team": team_state}


class IsmLabEnv(EnvBase):
    """A TorchRL `EnvBase` over one `BatchEnv` (its E worlds are the batch)."""

    batch_locked = True

    def __init__(
        self,
        env: BatchEnv,
        *,
        actions: str = "joint",
        state: str | StateFn | None = None,
        device: str | torch.device = "cpu",
        group: str = GROUP,
    ):
        if actions not in ACTIONS:
            raise UserError(f"unknown actions {actions!r}; use one of: {', '.join(ACTIONS)}")
        super().__init__(device=device, batch_size=torch.Size([env.n_envs]))
        self.batch_env, self.actions, self.group = env, actions, group
        if isinstance(state, str):
            if state not in STATES:
                raise UserError(f"unknown state {state!r}; use one of: {', '.join(STATES)} (or none)")
            state = STATES[state](env)
        self.state_fn = state
        self._pending_obs: np.ndarray | None = None  # observations after the last step's auto-reset,
        self._ended: np.ndarray | None = None  # and which worlds it reset
        self._episodes = np.ones(env.n_envs, np.int64)  # each world's running episode, for render()'s caption
        self._renderers: dict[str, FloorRenderer] = {}
        self._make_specs()

    # ----- specs --------------------------------------------------------------------------
    @property
    def n_robots(self) -> int:
        return self.batch_env.n_robots

    @property
    def episode_length(self) -> int:
        return self.batch_env.world_cfg.episode_length

    @property
    def agent_names(self) -> list[str]:
        return [f"robot_{i}" for i in range(self.n_robots)]

    def _make_specs(self) -> None:
        n, d = self.n_robots, self.batch_env.obs_dim
        obs = {
            self.group: Composite(observation=Unbounded((n, d), dtype=torch.float32, device=self.device), shape=(n,))
        }
        if self.state_fn is not None:
            size = self.state_fn(np.zeros((1, n, d), np.float32)).shape[-1]
            obs["state"] = Unbounded((size,), dtype=torch.float32, device=self.device)
        self.full_observation_spec_unbatched = Composite(obs, device=self.device)
        if self.actions == "joint":
            action = Categorical(N_JOINT, shape=(n,), dtype=torch.int64, device=self.device)
        else:
            action = MultiCategorical(
                torch.as_tensor(ACTION_NVEC).expand(n, -1),
                shape=(n, len(ACTION_NVEC)),
                dtype=torch.int64,
                device=self.device,
            )
        self.full_action_spec_unbatched = Composite(
            {self.group: Composite(action=action, shape=(n,))}, device=self.device
        )
        self.full_reward_spec_unbatched = Composite(
            {self.group: Composite(reward=Unbounded((n, 1), dtype=torch.float32, device=self.device), shape=(n,))},
            device=self.device,
        )
        flag = Categorical(2, shape=(1,), dtype=torch.bool, device=self.device)
        self.full_done_spec_unbatched = Composite(
            done=flag.clone(), terminated=flag.clone(), truncated=flag.clone(), device=self.device
        )

    # ----- the API ------------------------------------------------------------------------
    def branch_actions(self, action: torch.Tensor) -> np.ndarray:
        """The [E, N, 4] branch actions BatchEnv takes, from the action tensor."""
        a = action.detach().cpu().numpy()
        return JOINT_TO_BRANCHES[a] if self.actions == "joint" else a

    def _tensordict(self, obs: np.ndarray, group: dict, flags: dict) -> TensorDict:
        """One step's (or reset's) TensorDict: the group's entries with batch [E, N]."""
        group["observation"] = torch.from_numpy(obs).to(self.device)
        out = {self.group: TensorDict(group, batch_size=(*self.batch_size, self.n_robots), device=self.device), **flags}
        if self.state_fn is not None:
            out["state"] = torch.from_numpy(np.ascontiguousarray(self.state_fn(obs), np.float32)).to(self.device)
        return TensorDict(out, batch_size=self.batch_size, device=self.device)

    def _step(self, tensordict: TensorDictBase) -> TensorDictBase:
        obs, reward, done, info = self.batch_env.step(self.branch_actions(tensordict.get((self.group, "action"))))
        if done.any():
            self._episodes += done
            self._pending_obs, self._ended = obs, done
            obs = obs.copy()
            obs[done] = info["final_obs"]
        else:
            self._pending_obs = self._ended = None
        done_t = torch.from_numpy(done).to(self.device).unsqueeze(-1)
        reward_t = torch.from_numpy(reward).to(self.device).unsqueeze(-1)
        return self._tensordict(
            obs,
            {"reward": reward_t},
            {"done": done_t, "truncated": done_t.clone(), "terminated": torch.zeros_like(done_t)},
        )

    def _reset(self, tensordict: TensorDictBase | None = None, **kwargs) -> TensorDictBase:
        mask = None
        if tensordict is not None and "_reset" in tensordict.keys():
            mask = tensordict.get("_reset").reshape(-1).cpu().numpy()
        if (
            mask is not None
            and self._pending_obs is not None
            and self._ended is not None
            and np.array_equal(mask, self._ended)
        ):
            obs = self._pending_obs  # BatchEnv reset the ended worlds already; the others are where they were
        elif mask is None or mask.all():
            obs = self.batch_env.reset()
        else:
            raise RuntimeError(
                "a partial reset of worlds whose episodes have not ended: BatchEnv resets "
                "a world only when its episode ends (auto-reset)"
            )
        self._pending_obs = self._ended = None
        flag = torch.zeros((*self.batch_size, 1), dtype=torch.bool, device=self.device)
        return self._tensordict(obs, {}, {"done": flag, "truncated": flag.clone(), "terminated": flag.clone()})

    def render(self, mode: str = "rgb_array", world: int = 0) -> np.ndarray | None:
        """World `world`'s current decision as the PettingZoo env draws it
        (ism_lab/env/render.py): an (H, W, 3) uint8 picture, or shown on the screen with
        mode "human". BenchMARL films its evaluation videos through this."""
        renderer = self._renderers.setdefault(mode, FloorRenderer(mode))
        return renderer.render(self.batch_env, int(world), int(self._episodes[int(world)]))

    def _set_seed(self, seed: int | None) -> None:
        """New worlds from `seed` (BatchEnv's seeding); the next reset starts them."""
        if seed is not None:
            self.batch_env.reset(seed=int(seed))
            self._pending_obs = self._ended = None
            self._episodes[:] = 1


def make_torchrl_env(
    cfg,
    *,
    n_envs: int,
    seed: int | None = None,
    n_robots: int | None = None,
    layout: str | None = None,
    mode: str | None = None,
    actions: str = "joint",
    state: str | StateFn | None = None,
    device: str | torch.device = "cpu",
) -> IsmLabEnv:
    """The TorchRL env of an experiment (`ism_lab.config.ExperimentConfig`): its world, ISM,
    network model, layout and mode unless given."""
    env = BatchEnv(
        cfg.world,
        cfg.ism,
        layout=layout or cfg.layout,
        mode=mode or cfg.mode,
        n_envs=n_envs,
        n_robots=n_robots or cfg.world.n_robots,
        seed=cfg.seed if seed is None else seed,
        comm=cfg.comm,
    )
    return IsmLabEnv(env, actions=actions, state=state, device=device)
