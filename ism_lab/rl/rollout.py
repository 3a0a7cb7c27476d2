"""Collecting experience: n_envs worlds x n_robots robots x time_horizon steps.

Every robot is one "agent" row of the buffer (A = n_envs * n_robots); all rows go through
the same network, which is parameter sharing. The buffer is preallocated once and
overwritten every update, so collection allocates nothing per step.

A team network (CommNet) acts for a world's robots at once and reads who hears whom in
each decision (the env's `links`); the buffer keeps those links [T, E, N, N], so the
update recomputes exactly the forward pass the robots acted with.
"""

from __future__ import annotations

import copy
from dataclasses import dataclass, field

import numpy as np
import torch

from ism_lab.rl.networks import MultiCategorical, Policy
from ism_lab.rl.normalise import RunningMeanStd

EPISODE_KEYS = ("reward", "length", "packages", "trash_cleaned", "robots_shot", "trash_touched")


@dataclass
class Rollout:
    """One update's worth of experience, time-major: [T, A, ...]."""

    obs: torch.Tensor  # float32 [T, A, obs_dim]
    actions: torch.Tensor  # int64 [T, A, branches]
    logprobs: torch.Tensor  # float32 [T, A]
    values: torch.Tensor  # float32 [T, A], real return units
    rewards: torch.Tensor  # float32 [T, A], after time-limit bootstrapping (see collect)
    dones: torch.Tensor  # float32 [T, A], 1 where the robot's episode ended at step t
    next_value: torch.Tensor | None = None  # float32 [A], V(obs after the last step)
    finite: bool = True  # False when an observation or reward was NaN/Inf
    links: torch.Tensor | None = None  # bool [T, E, N, N] for a team network: who heard whom at step t

    @classmethod
    def allocate(
        cls, horizon: int, agents: int, obs_dim: int, branches: int, device, team: tuple[int, int] | None = None
    ) -> "Rollout":
        """`team` = (worlds, robots) for a team network, whose links the buffer keeps."""
        f = dict(dtype=torch.float32, device=device)
        links = torch.zeros((horizon, *team, team[1]), dtype=torch.bool, device=device) if team else None
        return cls(
            obs=torch.zeros((horizon, agents, obs_dim), **f),
            actions=torch.zeros((horizon, agents, branches), dtype=torch.int64, device=device),
            logprobs=torch.zeros((horizon, agents), **f),
            values=torch.zeros((horizon, agents), **f),
            rewards=torch.zeros((horizon, agents), **f),
            dones=torch.zeros((horizon, agents), **f),
            links=links,
        )


@dataclass
class EpisodeLog:
    """Robot-episodes that ended (from the env's info["episodes"]) and per-step rewards,
    accumulated until the trainer closes a summary window."""

    episodes: dict[str, list[np.ndarray]] = field(default_factory=lambda: {k: [] for k in EPISODE_KEYS})
    step_reward_sum: float = 0.0
    agent_steps: int = 0

    def add_step(self, rewards: np.ndarray, info: dict) -> None:
        self.step_reward_sum += float(rewards.sum())
        self.agent_steps += rewards.size
        ended = info.get("episodes") if info else None
        if ended:
            for k in EPISODE_KEYS:
                if k in ended:
                    self.episodes[k].append(np.asarray(ended[k], dtype=np.float64).ravel())

    def merge(self, other: "EpisodeLog") -> None:
        for k in EPISODE_KEYS:
            self.episodes[k].extend(other.episodes[k])
        self.step_reward_sum += other.step_reward_sum
        self.agent_steps += other.agent_steps

    def take(self) -> dict[str, float]:
        """Window statistics (NaN where no episode ended), then start a new window."""
        out: dict[str, float] = {}
        for k in EPISODE_KEYS:
            vals = np.concatenate(self.episodes[k]) if self.episodes[k] else np.zeros(0)
            out[k] = float(vals.mean()) if vals.size else float("nan")
        out["episodes"] = float(sum(len(v) for v in self.episodes["reward"]))
        out["step_reward"] = self.step_reward_sum / self.agent_steps if self.agent_steps else float("nan")
        self.episodes = {k: [] for k in EPISODE_KEYS}
        self.step_reward_sum, self.agent_steps = 0.0, 0
        return out


class Collector:
    """Owns the batch of worlds and the last observation; `collect` fills a Rollout.

    Acting runs on the CPU, next to the worlds, whatever device the network learns on:
    a batch of n_envs x n_robots rows is too small for a GPU to beat the round trips of
    every decision. With a network on a GPU the collector acts with a CPU twin of it,
    whose weights are handed over once per update (at the start of `collect`), fills a
    CPU copy of the buffer and hands the buffer over in one transfer at the end."""

    def __init__(self, env, net: Policy, value_norm: RunningMeanStd, gamma: float, device):
        self.env, self.net, self.value_norm, self.gamma = env, net, value_norm, gamma
        self.device = torch.device(device)
        self.dist = MultiCategorical(env.action_nvec, device=device)  # the update's (on the network's device)
        on_cpu = self.device.type == "cpu"
        self.act_net = net if on_cpu else copy.deepcopy(net).to("cpu")
        self.act_dist = self.dist if on_cpu else MultiCategorical(env.action_nvec)
        self._staging: Rollout | None = None
        self.n_envs, self.n_robots = env.n_envs, env.n_robots
        self.obs = self._to_torch(env.reset())
        self.links = self._links(env.links)
        self.log = EpisodeLog()

    def replace_obs(self, obs: np.ndarray) -> None:
        """The env was changed in place (a live change): act next on its new observation."""
        self.obs = self._to_torch(obs)
        self.links = self._links(self.env.links)

    @staticmethod
    def _to_torch(obs: np.ndarray) -> torch.Tensor:
        # [E, N, D] -> [E*N, D]: robot-major rows, a view of the env's array (no copy)
        return torch.from_numpy(np.ascontiguousarray(obs, dtype=np.float32)).reshape(-1, obs.shape[-1])

    @staticmethod
    def _links(links: np.ndarray | None) -> torch.Tensor | None:
        """Who hears whom (E, N, N) as a tensor; None for a method without messages."""
        return None if links is None else torch.from_numpy(np.ascontiguousarray(links))

    def sync_weights(self) -> None:
        """Hand the learner's weights to the acting twin (nothing to do on the CPU)."""
        if self.act_net is not self.net:
            with torch.no_grad():
                for mine, theirs in zip(self.act_net.state_dict().values(), self.net.state_dict().values()):
                    mine.copy_(theirs)

    @torch.inference_mode()
    def _act(self, obs: torch.Tensor, links: torch.Tensor | None):
        logits, value_n = self.act_net(obs, links)
        actions, logprob = self.act_dist.sample_with_log_prob(logits)
        return actions, logprob, self.value_norm.denormalise(value_n)

    @torch.inference_mode()
    def value(self, obs: torch.Tensor, links: torch.Tensor | None = None) -> torch.Tensor:
        return self.value_norm.denormalise(self.act_net(obs, links)[1])

    def _cpu_buffer(self, buf: Rollout) -> Rollout:
        """`buf` itself on the CPU; else a CPU buffer of its shapes (allocated once)."""
        if buf.obs.device.type == "cpu":
            return buf
        s = self._staging
        if (
            s is None
            or s.obs.shape != buf.obs.shape
            or (s.links is None) != (buf.links is None)
            or (s.links is not None and buf.links is not None and s.links.shape != buf.links.shape)
        ):
            T, A, D = buf.obs.shape
            team = None if buf.links is None else (buf.links.shape[1], buf.links.shape[2])
            s = self._staging = Rollout.allocate(T, A, D, buf.actions.shape[-1], "cpu", team=team)
        return s

    def collect(self, buf: Rollout) -> Rollout:
        """Fill `buf` with its horizon of decisions by the current network."""
        self.sync_weights()
        out = self._cpu_buffer(buf)
        out.finite = True
        horizon = out.obs.shape[0]
        for t in range(horizon):
            obs = self.obs
            if not _all_finite(obs):
                # Act on a cleaned copy so collection can go on; the update is skipped.
                out.finite = False
                obs = torch.nan_to_num(obs, nan=0.0, posinf=0.0, neginf=0.0)
            actions, logprob, value = self._act(obs, self.links)
            if out.links is not None and self.links is not None:  # a team buffer: a team network's links
                out.links[t] = self.links
            out.obs[t] = obs
            out.actions[t] = actions
            out.logprobs[t] = logprob
            out.values[t] = value

            env_actions = actions.numpy().reshape(self.n_envs, self.n_robots, -1)
            next_obs, rew, done, info = self.env.step(env_actions)
            rew = np.asarray(rew, dtype=np.float32)
            if not np.isfinite(rew).all():
                out.finite = False
                rew = np.nan_to_num(rew, nan=0.0, posinf=0.0, neginf=0.0)
            self.log.add_step(rew, info)
            self.obs = self._to_torch(next_obs)
            self.links = self._links(self.env.links)

            rew_t = torch.from_numpy(rew).reshape(-1)
            done = np.asarray(done, dtype=bool)
            if done.any():
                done_t = torch.from_numpy(np.repeat(done.astype(np.float32), self.n_robots))
                # Episodes end only by the time limit (SPEC 3), which is a truncation, not a
                # terminal state: add gamma * V(s_T) to the last reward and cut the trace there
                # (as ML-Agents does for interrupted episodes). The env auto-resets and reports
                # s_T as info["final_obs"]; without it the new episode's first observation is a
                # close stand-in, because items keep running across episodes.
                final = info.get("final_obs") if info else None
                boot_obs, boot_links = self.obs, self.links
                if final is not None:  # [k, N, D] for the k worlds that ended
                    full = np.asarray(next_obs, dtype=np.float32).copy()
                    full[done] = final
                    boot_obs = self._to_torch(full)
                    if "final_links" in info:  # and who heard whom in those last decisions
                        links = self.env.links.copy()
                        links[done] = info["final_links"]
                        boot_links = self._links(links)
                boot = self.value(torch.nan_to_num(boot_obs), boot_links)
                out.rewards[t] = rew_t + self.gamma * boot * done_t
                out.dones[t] = done_t
            else:
                out.rewards[t] = rew_t
                out.dones[t].zero_()
        out.next_value = self.value(torch.nan_to_num(self.obs), self.links)
        if out is not buf:  # one transfer to the learner's device
            for name in ("obs", "actions", "logprobs", "values", "rewards", "dones", "links"):
                if getattr(buf, name) is not None:
                    getattr(buf, name).copy_(getattr(out, name), non_blocking=True)
            buf.next_value = out.next_value.to(buf.obs.device)
            buf.finite = out.finite
        return buf


def _all_finite(x: torch.Tensor) -> bool:
    """No NaN or Inf in x. A finite sum already says so (a NaN or an Inf anywhere makes
    the sum non-finite), in one pass without a temporary; only a non-finite sum, which
    finite values could also give by overflowing, is looked at element by element."""
    return bool(torch.isfinite(x.sum())) or bool(torch.isfinite(x).all())
