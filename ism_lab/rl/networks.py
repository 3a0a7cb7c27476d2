"""The actor-critic that every robot of a team shares, and its MultiDiscrete action
distribution.

Why this shape (measured on the 2-core CI machine, see docs/ppo.md): the first layer
(obs_dim x hidden) is nearly all of the compute, so the actor and the critic share one
trunk of two 128-unit layers by default; a separate critic doubles the update cost.
"""

from __future__ import annotations

import math

import numpy as np
import torch
from torch import nn

# A finite stand-in for -inf on the padded slots of short action branches: exp() of it
# is exactly 0, and 0 * (-1e8) stays 0 in the entropy (with -inf it would be NaN).
_PAD_LOGIT = -1e8


def layer_init(layer: nn.Linear, std: float = math.sqrt(2), bias: float = 0.0) -> nn.Linear:
    """Orthogonal weights, constant bias (CleanRL / the PPO implementation-details list)."""
    nn.init.orthogonal_(layer.weight, std)
    nn.init.constant_(layer.bias, bias)
    return layer


def mlp(in_dim: int, hidden: int, layers: int) -> nn.Sequential:
    mods: list[nn.Module] = []
    for i in range(layers):
        mods += [layer_init(nn.Linear(in_dim if i == 0 else hidden, hidden)), nn.ReLU()]
    return nn.Sequential(*mods)


class ActorCritic(nn.Module):
    """obs [B, obs_dim] -> (logits [B, sum(nvec)], value [B]).

    The value is in normalised-return units when the trainer normalises values; the
    trainer owns that scale (`ism_lab.rl.normalise`)."""

    def __init__(self, obs_dim: int, nvec, hidden_units: int = 128, num_layers: int = 2,
                 shared_trunk: bool = True):
        super().__init__()
        self.obs_dim = int(obs_dim)
        self.nvec = [int(n) for n in nvec]
        self.hidden_units = int(hidden_units)
        self.num_layers = int(num_layers)
        self.shared_trunk = bool(shared_trunk)
        self.actor_body = mlp(self.obs_dim, hidden_units, num_layers)
        self.critic_body = None if shared_trunk else mlp(self.obs_dim, hidden_units, num_layers)
        # Small policy-head gain: near-uniform first actions, so early exploration is even.
        self.actor_head = layer_init(nn.Linear(hidden_units, sum(self.nvec)), std=0.01)
        self.critic_head = layer_init(nn.Linear(hidden_units, 1), std=1.0)

    def spec(self) -> dict:
        """Everything needed to rebuild this network (stored in checkpoints)."""
        return {"obs_dim": self.obs_dim, "nvec": list(self.nvec), "hidden_units": self.hidden_units,
                "num_layers": self.num_layers, "shared_trunk": self.shared_trunk}

    @classmethod
    def from_spec(cls, spec: dict) -> "ActorCritic":
        return cls(spec["obs_dim"], spec["nvec"], spec["hidden_units"], spec["num_layers"], spec["shared_trunk"])

    def forward(self, obs: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        h = self.actor_body(obs)
        logits = self.actor_head(h)
        value = self.critic_head(h if self.critic_body is None else self.critic_body(obs)).squeeze(-1)
        return logits, value


class PolicyLogits(nn.Module):
    """Just the action logits: what `export-onnx` writes and what a deployment runs."""

    def __init__(self, net: ActorCritic):
        super().__init__()
        self.net = net

    def forward(self, obs: torch.Tensor) -> torch.Tensor:
        return self.net(obs)[0]


class MultiCategorical:
    """Independent categorical branches (ML-Agents' MultiDiscrete) evaluated in one shot.

    The flat logits [B, sum(nvec)] are scattered into a padded [B, branches, max(nvec)]
    block so one log_softmax serves every branch; this is ~1.4x faster on CPU than one
    torch.distributions.Categorical per branch."""

    def __init__(self, nvec, device=None):
        nvec = [int(n) for n in nvec]
        width = max(nvec)
        # index into [logits | pad] for every padded slot; the pad column is the last one
        index = np.full((len(nvec), width), sum(nvec), dtype=np.int64)
        start = 0
        for b, n in enumerate(nvec):
            index[b, :n] = np.arange(start, start + n)
            start += n
        self.nvec = nvec
        self.index = torch.as_tensor(index.reshape(-1), device=device)
        self.shape = (len(nvec), width)

    def log_probs(self, logits: torch.Tensor) -> torch.Tensor:
        """Per-branch log-probabilities, padded: [B, branches, max(nvec)]."""
        pad = torch.full((logits.shape[0], 1), _PAD_LOGIT, dtype=logits.dtype, device=logits.device)
        padded = torch.cat([logits, pad], dim=1)[:, self.index].view(-1, *self.shape)
        return torch.log_softmax(padded, dim=-1)

    def sample(self, logits: torch.Tensor, deterministic: bool = False) -> torch.Tensor:
        """Actions [B, branches] (int64). Gumbel-max draws from the torch global RNG, so a
        seeded run samples the same actions; deterministic=True takes each branch's mode."""
        logp = self.log_probs(logits)
        if deterministic:
            return logp.argmax(-1)
        u = torch.rand(logp.shape, dtype=logp.dtype, device=logp.device).clamp_(1e-12, 1.0 - 1e-7)
        return (logp - torch.log(-torch.log(u))).argmax(-1)

    def log_prob_entropy(self, logits: torch.Tensor, actions: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """Joint log-probability of `actions` [B, branches] and the summed branch entropy."""
        logp = self.log_probs(logits)
        lp = logp.gather(-1, actions.unsqueeze(-1)).squeeze(-1).sum(-1)
        entropy = -(logp.exp() * logp).sum((-1, -2))
        return lp, entropy
