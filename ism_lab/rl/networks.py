"""The actor-critic that every robot of a team shares, and its MultiDiscrete action
distribution.

Why this shape (measured on the 2-core CI machine, see docs/ppo.md): the first layer
(obs_dim x hidden) is nearly all of the compute, so the actor and the critic share one
trunk of two 128-unit layers by default; a separate critic doubles the update cost.

Encoders (`ppo.encoder`): `mlp` feeds the flat observation to the trunk. `cnn` reads
the local grid (5 x 10 x 10) and the ISM (3 x 10 x 10) as images, each through a small
conv stack in the manner of ML-Agents' "simple" visual encoder scaled to a 10 x 10 grid
(a 4 x 4 stride-2 convolution, then a 3 x 3 one, then a dense layer), and joins their
features with the robot's own state before the trunk.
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


def conv_stack(shape, channels, features: int) -> nn.Sequential:
    """An image (C, H, W) -> `features` values. 4 x 4 stride 2 then 3 x 3 (a grid smaller
    than 4 cells keeps its size: 3 x 3 stride 1), then a dense layer."""
    c, h, w = (int(v) for v in shape)
    big = min(h, w) >= 4
    first = nn.Conv2d(c, channels[0], 4 if big else 3, stride=2 if big else 1, padding=1)
    second = nn.Conv2d(channels[0], channels[1], 3, stride=1, padding=1)
    body = nn.Sequential(layer_init(first), nn.ReLU(), layer_init(second), nn.ReLU(), nn.Flatten())
    with torch.no_grad():
        flat = body(torch.zeros(1, c, h, w)).shape[1]
    return nn.Sequential(*body, layer_init(nn.Linear(flat, features)), nn.ReLU())


class GridEncoder(nn.Module):
    """obs [B, grid | own state | ISM] -> [B, features * images + own]: the local grid and
    the ISM through conv stacks, the robot's own state as it is."""

    def __init__(self, layout: dict, channels, features: int):
        super().__init__()
        self.grid_shape = tuple(int(v) for v in layout["grid"])
        self.own = int(layout["own"])
        self.ism_shape = tuple(int(v) for v in layout["ism"]) if layout.get("ism") else None
        self.grid_size = int(np.prod(self.grid_shape))
        self.grid = conv_stack(self.grid_shape, channels, features)
        self.ism = conv_stack(self.ism_shape, channels, features) if self.ism_shape else None
        self.out_dim = features * (2 if self.ism is not None else 1) + self.own

    def forward(self, obs: torch.Tensor) -> torch.Tensor:
        g, o = self.grid_size, self.grid_size + self.own
        parts = [self.grid(obs[:, :g].reshape(-1, *self.grid_shape)), obs[:, g:o]]
        if self.ism is not None:
            parts.append(self.ism(obs[:, o:].reshape(-1, *self.ism_shape)))
        return torch.cat(parts, dim=1)


def make_encoder(encoder: str, obs_dim: int, layout: dict | None, channels, features: int) -> nn.Module:
    if encoder == "mlp":
        enc = nn.Identity()
        enc.out_dim = obs_dim
        return enc
    if encoder == "cnn":
        if layout is None:
            raise ValueError("the cnn encoder needs the observation layout (grid, own, ism shapes)")
        return GridEncoder(layout, channels, features)
    raise ValueError(f"unknown encoder {encoder!r}: use mlp or cnn")


class ActorCritic(nn.Module):
    """obs [B, obs_dim] -> (logits [B, sum(nvec)], value [B]).

    The value is in normalised-return units when the trainer normalises values; the
    trainer owns that scale (`ism_lab.rl.normalise`)."""

    def __init__(self, obs_dim: int, nvec, hidden_units: int = 128, num_layers: int = 2,
                 shared_trunk: bool = True, encoder: str = "mlp", layout: dict | None = None,
                 cnn_channels=(16, 32), cnn_features: int = 64):
        super().__init__()
        self.obs_dim = int(obs_dim)
        self.nvec = [int(n) for n in nvec]
        self.hidden_units = int(hidden_units)
        self.num_layers = int(num_layers)
        self.shared_trunk = bool(shared_trunk)
        self.encoder_name = encoder
        self.layout = _plain_layout(layout)
        self.cnn_channels = [int(c) for c in cnn_channels]
        self.cnn_features = int(cnn_features)
        if self.layout is not None and _layout_size(self.layout) != self.obs_dim:
            raise ValueError(f"observation layout {self.layout} does not add up to obs_dim {self.obs_dim}")

        def encoder_and_trunk():
            enc = make_encoder(encoder, self.obs_dim, self.layout, self.cnn_channels, self.cnn_features)
            # an mlp reads the observation as it is (and keeps the parameter names of
            # checkpoints from before encoders existed)
            return (None if encoder == "mlp" else enc), mlp(enc.out_dim, hidden_units, num_layers)

        self.actor_encoder, self.actor_body = encoder_and_trunk()
        self.critic_encoder, self.critic_body = (None, None) if shared_trunk else encoder_and_trunk()
        # Small policy-head gain: near-uniform first actions, so early exploration is even.
        self.actor_head = layer_init(nn.Linear(hidden_units, sum(self.nvec)), std=0.01)
        self.critic_head = layer_init(nn.Linear(hidden_units, 1), std=1.0)

    def spec(self) -> dict:
        """Everything needed to rebuild this network (stored in checkpoints)."""
        return {"obs_dim": self.obs_dim, "nvec": list(self.nvec), "hidden_units": self.hidden_units,
                "num_layers": self.num_layers, "shared_trunk": self.shared_trunk, "encoder": self.encoder_name,
                "layout": self.layout, "cnn_channels": list(self.cnn_channels), "cnn_features": self.cnn_features}

    @classmethod
    def from_spec(cls, spec: dict) -> "ActorCritic":
        # checkpoints written before encoders existed hold an mlp and no layout
        return cls(spec["obs_dim"], spec["nvec"], spec["hidden_units"], spec["num_layers"], spec["shared_trunk"],
                   encoder=spec.get("encoder", "mlp"), layout=spec.get("layout"),
                   cnn_channels=spec.get("cnn_channels", (16, 32)), cnn_features=spec.get("cnn_features", 64))

    @classmethod
    def for_env(cls, ppo, layout: dict, nvec) -> "ActorCritic":
        """The network a PPOConfig asks for, for observations laid out as `layout`
        (`ism_lab.env.observation_layout`)."""
        return cls(_layout_size(layout), nvec, ppo.hidden_units, ppo.num_layers, ppo.shared_trunk,
                   encoder=ppo.encoder, layout=layout, cnn_channels=ppo.cnn_channels, cnn_features=ppo.cnn_features)

    def forward(self, obs: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        h = self.actor_body(obs if self.actor_encoder is None else self.actor_encoder(obs))
        logits = self.actor_head(h)
        if self.critic_body is not None:
            h = self.critic_body(obs if self.critic_encoder is None else self.critic_encoder(obs))
        value = self.critic_head(h).squeeze(-1)
        return logits, value


def _plain_layout(layout: dict | None) -> dict | None:
    if layout is None:
        return None
    return {"grid": [int(v) for v in layout["grid"]], "own": int(layout["own"]),
            "ism": [int(v) for v in layout["ism"]] if layout.get("ism") else None}


def _layout_size(layout: dict) -> int:
    return int(np.prod(layout["grid"])) + int(layout["own"]) + (int(np.prod(layout["ism"])) if layout.get("ism") else 0)


def same_network(spec_a: dict, spec_b: dict) -> bool:
    """Do two specs describe the same network? (A checkpoint from before encoders
    existed matches the mlp it holds.)"""
    a, b = ActorCritic.from_spec(spec_a).spec(), ActorCritic.from_spec(spec_b).spec()
    if a["encoder"] == b["encoder"] == "mlp":  # the layout does not shape an mlp
        a["layout"] = b["layout"] = None
    return a == b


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

    def sample(self, logits: torch.Tensor, deterministic: bool = False,
               generator: torch.Generator | None = None) -> torch.Tensor:
        """Actions [B, branches] (int64). Gumbel-max draws from the torch global RNG, so a
        seeded run samples the same actions, or from `generator` when given (the arena:
        each floor's player has its own, so the same policy on two floors draws the same
        actions whatever else uses the global one); deterministic=True takes each
        branch's mode."""
        logp = self.log_probs(logits)
        if deterministic:
            return logp.argmax(-1)
        u = torch.rand(logp.shape, dtype=logp.dtype, device=logp.device, generator=generator)
        u = u.clamp_(1e-12, 1.0 - 1e-7)
        return (logp - torch.log(-torch.log(u))).argmax(-1)

    def log_prob_entropy(self, logits: torch.Tensor, actions: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """Joint log-probability of `actions` [B, branches] and the summed branch entropy."""
        logp = self.log_probs(logits)
        lp = logp.gather(-1, actions.unsqueeze(-1)).squeeze(-1).sum(-1)
        entropy = -(logp.exp() * logp).sum((-1, -2))
        return lp, entropy
