"""The PPO update (SPEC section 7), CleanRL-style: what one batch of decisions teaches.

    decayed      the annealing of learning rate, clip range and entropy coefficient
    compute_gae  generalised advantage estimation over the [T, A] rollout
    ppo_update   num_epoch passes of shuffled minibatches of the clipped objective

Minibatches are drawn in groups: one robot-step each, or, for a team network (CommNet,
whose forward pass mixes the messages of a world's robots), every robot of one world at
one decision, with the links they acted with, so each robot's loss is computed with
exactly the messages it heard. A minibatch then holds batch_size // N such groups.

A NaN/Inf in the advantages, the loss or the gradient makes `ppo_update` return None
before the step that would spread it; the trainer then puts the network back.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch

from ism_lab.ppo_config import PPOConfig
from ism_lab.rl.networks import MultiCategorical, Policy
from ism_lab.rl.normalise import RunningMeanStd
from ism_lab.rl.rollout import Rollout


def decayed(schedule: str, initial: float, minimum: float, step: int, max_steps: int) -> float:
    """ML-Agents' DecayedValue: linear from `initial` at step 0 to `minimum` at max_steps."""
    if schedule == "constant":
        return initial
    frac = min(max(step / max_steps, 0.0), 1.0)
    return (initial - minimum) * (1.0 - frac) + minimum


# ----------------------------------------------------------------------------- GAE


def compute_gae(buf: Rollout, gamma: float, lambd: float) -> tuple[torch.Tensor, torch.Tensor]:
    """Generalised advantage estimation over the [T, A] rollout (real return units).
    A done at step t cuts the trace after t (its bootstrap is already in the reward)."""
    if buf.next_value is None:
        raise ValueError("the rollout has no bootstrap value: collect it first (Collector.collect sets next_value)")
    next_value = buf.next_value
    horizon = buf.rewards.shape[0]
    advantages = torch.zeros_like(buf.rewards)
    last = torch.zeros_like(next_value)
    for t in reversed(range(horizon)):
        next_values = next_value if t == horizon - 1 else buf.values[t + 1]
        nonterminal = 1.0 - buf.dones[t]
        delta = buf.rewards[t] + gamma * next_values * nonterminal - buf.values[t]
        last = delta + gamma * lambd * nonterminal * last
        advantages[t] = last
    return advantages, advantages + buf.values


# ----------------------------------------------------------------------------- the update

# Adam and the gradient clipping over all parameters at once (torch's foreach kernels):
# the same numbers as one tensor at a time, measured bit for bit, in fewer calls.
_FOREACH = True


def make_optimizer(net: torch.nn.Module, cfg: PPOConfig) -> torch.optim.Adam:
    """The optimiser ppo_update steps: Adam (eps from the config), foreach."""
    return torch.optim.Adam(net.parameters(), lr=cfg.learning_rate, eps=cfg.adam_eps, foreach=_FOREACH)


@dataclass
class UpdateStats:
    policy_loss: float
    value_loss: float
    entropy: float
    approx_kl: float
    clip_fraction: float


def ppo_update(
    net: Policy,
    optimizer: torch.optim.Optimizer,
    dist: MultiCategorical,
    value_norm: RunningMeanStd,
    buf: Rollout,
    cfg: PPOConfig,
    clip: float,
    beta: float,
) -> UpdateStats | None:
    """num_epoch passes over the rollout in shuffled minibatches of batch_size.
    Returns None (and changes nothing the caller cannot restore) on a NaN/Inf."""
    advantages, returns = compute_gae(buf, cfg.gamma, cfg.lambd)
    if not (torch.isfinite(advantages).all() and torch.isfinite(returns).all()):
        return None

    # flatten time and agents: every robot-step is one sample
    b_obs = buf.obs.reshape(-1, buf.obs.shape[-1])
    b_actions = buf.actions.reshape(-1, buf.actions.shape[-1])
    # the unit of sampling: one robot-step (G = 1), or a world's N robots at one decision
    # (rows t*A + e*N .. t*A + e*N + N-1 of the flat buffer, links [t, e]) for a team network
    G = 1 if buf.links is None else buf.links.shape[-1]
    b_links = None if buf.links is None else buf.links.reshape(-1, G, G)

    # value normalisation: the critic regresses returns in running-std units
    b_returns = returns.reshape(-1)
    value_norm.update(b_returns)
    # the per-sample numbers in the rows of one block, so one gather serves a minibatch
    # (and each stays contiguous: a reduction over a strided view may round otherwise)
    b_scalars = torch.stack(
        [
            buf.logprobs.reshape(-1),
            advantages.reshape(-1),
            value_norm.normalise(b_returns),
            value_norm.normalise(buf.values.reshape(-1)),
        ]
    )

    n_groups = b_obs.shape[0] // G
    per_batch = max(1, cfg.batch_size // G)
    team = torch.arange(G, device=b_obs.device)
    # a minibatch's samples are gathered into buffers allocated once per update
    rows = min(per_batch, n_groups) * G
    mb_obs_buf = b_obs.new_empty((rows, b_obs.shape[1]))
    mb_actions_buf = b_actions.new_empty((rows, b_actions.shape[1]))
    params = [p for p in net.parameters()]
    sums = np.zeros(5)
    count = 0
    for _epoch in range(cfg.num_epoch):
        perm = torch.randperm(n_groups, device=b_obs.device)
        for start in range(0, n_groups, per_batch):
            groups = perm[start : start + per_batch]
            idx = groups if G == 1 else (groups[:, None] * G + team).reshape(-1)
            links = None if b_links is None else b_links[groups]
            n = idx.shape[0]
            mb_obs = torch.index_select(b_obs, 0, idx, out=mb_obs_buf[:n])
            mb_actions = torch.index_select(b_actions, 0, idx, out=mb_actions_buf[:n])
            mb_logprob, mb_adv, target, old = torch.index_select(b_scalars, 1, idx)
            logits, new_value_n = net(mb_obs, links)
            new_logprob, entropy = dist.log_prob_entropy(logits, mb_actions)
            logratio = new_logprob - mb_logprob
            ratio = logratio.exp()

            if cfg.normalize_advantage:
                mb_adv = (mb_adv - mb_adv.mean()) / (mb_adv.std() + 1e-8)

            # clipped surrogate objective
            pg_loss = torch.max(-mb_adv * ratio, -mb_adv * torch.clamp(ratio, 1 - clip, 1 + clip)).mean()

            # value loss, clipped around the rollout's prediction (ML-Agents, CleanRL)
            v_loss_unclipped = (new_value_n - target) ** 2
            if cfg.clip_value_loss:
                v_clipped = old + torch.clamp(new_value_n - old, -clip, clip)
                v_loss = torch.max(v_loss_unclipped, (v_clipped - target) ** 2).mean()
            else:
                v_loss = v_loss_unclipped.mean()

            entropy_mean = entropy.mean()
            loss = pg_loss + cfg.value_coef * v_loss - beta * entropy_mean
            if not torch.isfinite(loss):
                return None

            optimizer.zero_grad(set_to_none=True)
            loss.backward()
            grad_norm = torch.nn.utils.clip_grad_norm_(params, cfg.max_grad_norm, foreach=_FOREACH)
            if not torch.isfinite(grad_norm):
                return None
            optimizer.step()

            with torch.no_grad():
                approx_kl = ((ratio - 1) - logratio).mean()
                clip_frac = ((ratio - 1.0).abs() > clip).float().mean()
                stats = torch.stack([pg_loss, v_loss, entropy_mean, approx_kl, clip_frac]).tolist()
            sums += stats
            count += 1
    return UpdateStats(*(sums / max(count, 1)))
