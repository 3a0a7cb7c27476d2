"""The actor-critic that every robot of a team shares, and its MultiDiscrete action
distribution. Which network a method gets (`ism_lab/methods.py`): `make_network`, and
`network_from_spec` to rebuild one from a checkpoint.

    ActorCritic         local, global, shared; and mappo, whose critic alone reads the
                        ISM-Global part of the observation (`critic_ism` in the layout)
    CommNetActorCritic  commnet: a team's robots at once, each reading the mean of its
                        teammates' learned messages in its second layer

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
from typing import TypeVar

import numpy as np
import torch
from torch import nn

from ism_lab.env.batch import observation_size
from ism_lab.errors import UserError
from ism_lab.methods import METHODS

# A finite stand-in for -inf on the padded slots of short action branches: exp() of it
# is exactly 0, and 0 * (-1e8) stays 0 in the entropy (with -inf it would be NaN).
_PAD_LOGIT = -1e8


_Layer = TypeVar("_Layer", nn.Linear, nn.Conv2d)


def layer_init(layer: _Layer, std: float = math.sqrt(2), bias: float = 0.0) -> _Layer:
    """Orthogonal weights, constant bias (CleanRL / the PPO implementation-details list)."""
    nn.init.orthogonal_(layer.weight, std)
    if layer.bias is not None:  # every layer here is built with one
        nn.init.constant_(layer.bias, bias)
    return layer


# Every ReLU here works in place on the output of the layer before it (a Linear or a
# Conv2d, whose backward needs its input, not its output): the same numbers, one
# activation-sized allocation less per layer and pass.
def relu() -> nn.ReLU:
    return nn.ReLU(inplace=True)


def mlp(in_dim: int, hidden: int, layers: int) -> nn.Sequential:
    mods: list[nn.Module] = []
    for i in range(layers):
        mods += [layer_init(nn.Linear(in_dim if i == 0 else hidden, hidden)), relu()]
    return nn.Sequential(*mods)


def conv_stack(shape, channels, features: int) -> nn.Sequential:
    """An image (C, H, W) -> `features` values. 4 x 4 stride 2 then 3 x 3 (a grid smaller
    than 4 cells keeps its size: 3 x 3 stride 1), then a dense layer."""
    c, h, w = (int(v) for v in shape)
    big = min(h, w) >= 4
    first = nn.Conv2d(c, channels[0], 4 if big else 3, stride=2 if big else 1, padding=1)
    second = nn.Conv2d(channels[0], channels[1], 3, stride=1, padding=1)
    body = nn.Sequential(layer_init(first), relu(), layer_init(second), relu(), nn.Flatten())
    with torch.no_grad():
        flat = body(torch.zeros(1, c, h, w)).shape[1]
    return nn.Sequential(*body, layer_init(nn.Linear(flat, features)), relu())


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
        if self.ism is not None and self.ism_shape is not None:  # set together in __init__
            parts.append(self.ism(obs[:, o:].reshape(-1, *self.ism_shape)))
        return torch.cat(parts, dim=1)


class FlatEncoder(nn.Identity):
    """The mlp encoder: the flat observation as it is, `out_dim` values."""

    def __init__(self, out_dim: int):
        super().__init__()
        self.out_dim = out_dim


def make_encoder(encoder: str, obs_dim: int, layout: dict | None, channels, features: int) -> FlatEncoder | GridEncoder:
    if encoder == "mlp":
        return FlatEncoder(obs_dim)
    if encoder == "cnn":
        if layout is None:
            raise ValueError("the cnn encoder needs the observation layout (grid, own, ism shapes)")
        return GridEncoder(layout, channels, features)
    raise ValueError(f"unknown encoder {encoder!r}: use mlp or cnn")


def ism_branch(encoder: str, shape, hidden_units: int, channels, features: int) -> tuple[nn.Module, int]:
    """A flat ISM [B, L*d*d] -> features: a conv stack (cnn) or one dense layer (mlp)."""
    if encoder == "cnn":
        return nn.Sequential(
            nn.Unflatten(1, tuple(int(v) for v in shape)), conv_stack(shape, channels, features)
        ), features
    return mlp(int(np.prod(shape)), hidden_units, 1), hidden_units


class ActorCritic(nn.Module):
    """obs [B, obs_dim] -> (logits [B, sum(nvec)], value [B]).

    The policy reads the first `actor_dim` values of the observation: all of them, except
    in mode mappo, whose layout has a `critic_ism` after the local part. The critic then
    reads that matrix too: with the shared trunk (the default) the trunk's features and
    the matrix's (a conv stack or a dense layer) go through one more hidden layer to the
    value head, so the policy's network is Local's exactly; with `shared_trunk: false`
    the critic is a network of its own over the whole observation (MAPPO's separate
    critic). docs/BASELINES.md says why.

    The value is in normalised-return units when the trainer normalises values; the
    trainer owns that scale (`ism_lab.rl.normalise`)."""

    team = False  # one robot's observation is enough to act (CommNetActorCritic: the whole team)

    def __init__(
        self,
        obs_dim: int,
        nvec,
        hidden_units: int = 128,
        num_layers: int = 2,
        shared_trunk: bool = True,
        encoder: str = "mlp",
        layout: dict | None = None,
        cnn_channels=(16, 32),
        cnn_features: int = 64,
        method: str | None = None,
    ):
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
        self.method = method  # None: a checkpoint from before methods were recorded (local, global or shared)
        if self.layout is not None and observation_size(self.layout) != self.obs_dim:
            raise ValueError(f"observation layout {self.layout} does not add up to obs_dim {self.obs_dim}")
        critic_ism = self.layout.get("critic_ism") if self.layout else None
        actor_layout = {k: v for k, v in self.layout.items() if k != "critic_ism"} if self.layout else None
        # critic_ism is set only where there is a layout, so actor_layout is then a dict
        self.actor_dim = observation_size(actor_layout) if critic_ism and actor_layout is not None else self.obs_dim

        def encoder_and_trunk(layout: dict | None, width: int) -> tuple[nn.Module | None, nn.Sequential]:
            enc = make_encoder(encoder, width, layout, self.cnn_channels, self.cnn_features)
            # an mlp reads the observation as it is (and keeps the parameter names of
            # checkpoints from before encoders existed)
            return (None if encoder == "mlp" else enc), mlp(enc.out_dim, hidden_units, num_layers)

        self.actor_encoder, self.actor_body = encoder_and_trunk(actor_layout, self.actor_dim)
        critic_layout = {**actor_layout, "ism": critic_ism} if critic_ism and actor_layout is not None else self.layout
        self.critic_encoder: nn.Module | None
        self.critic_body: nn.Sequential | None
        self.critic_encoder, self.critic_body = (
            (None, None) if shared_trunk else encoder_and_trunk(critic_layout, self.obs_dim)
        )
        # Small policy-head gain: near-uniform first actions, so early exploration is even.
        self.actor_head = layer_init(nn.Linear(hidden_units, sum(self.nvec)), std=0.01)
        self.critic_head = layer_init(nn.Linear(hidden_units, 1), std=1.0)
        self.critic_ism: nn.Module | None = None
        self.critic_mix: nn.Sequential | None = None
        if critic_ism and shared_trunk:
            self.critic_ism, width = ism_branch(encoder, critic_ism, hidden_units, self.cnn_channels, self.cnn_features)
            self.critic_mix = mlp(hidden_units + width, hidden_units, 1)

    def spec(self) -> dict:
        """Everything needed to rebuild this network (stored in checkpoints)."""
        return {
            "obs_dim": self.obs_dim,
            "nvec": list(self.nvec),
            "hidden_units": self.hidden_units,
            "num_layers": self.num_layers,
            "shared_trunk": self.shared_trunk,
            "encoder": self.encoder_name,
            "layout": self.layout,
            "cnn_channels": list(self.cnn_channels),
            "cnn_features": self.cnn_features,
            "method": self.method,
        }

    @classmethod
    def from_spec(cls, spec: dict) -> "ActorCritic":
        # checkpoints written before encoders existed hold an mlp and no layout
        return cls(
            spec["obs_dim"],
            spec["nvec"],
            spec["hidden_units"],
            spec["num_layers"],
            spec["shared_trunk"],
            encoder=spec.get("encoder", "mlp"),
            layout=spec.get("layout"),
            cnn_channels=spec.get("cnn_channels", (16, 32)),
            cnn_features=spec.get("cnn_features", 64),
            method=spec.get("method"),
        )

    @classmethod
    def for_env(cls, ppo, layout: dict, nvec, method: str | None = None) -> "ActorCritic":
        """The network a PPOConfig asks for, for observations laid out as `layout`
        (`ism_lab.env.observation_layout`)."""
        return cls(
            observation_size(layout),
            nvec,
            ppo.hidden_units,
            ppo.num_layers,
            ppo.shared_trunk,
            encoder=ppo.encoder,
            layout=layout,
            cnn_channels=ppo.cnn_channels,
            cnn_features=ppo.cnn_features,
            method=method,
        )

    def _actor_features(self, obs: torch.Tensor) -> torch.Tensor:
        x = obs if obs.shape[1] == self.actor_dim else obs[:, : self.actor_dim]
        return self.actor_body(x if self.actor_encoder is None else self.actor_encoder(x))

    def logits(self, obs: torch.Tensor, links: torch.Tensor | None = None) -> torch.Tensor:
        """The policy alone (what a robot runs, what `export-onnx` writes): obs [B, actor_dim]
        or the whole observation [B, obs_dim]; `links` is for the team networks' sake."""
        return self.actor_head(self._actor_features(obs))

    def forward(self, obs: torch.Tensor, links: torch.Tensor | None = None) -> tuple[torch.Tensor, torch.Tensor]:
        h = self._actor_features(obs)
        logits = self.actor_head(h)
        if self.critic_body is not None:
            h = self.critic_body(obs if self.critic_encoder is None else self.critic_encoder(obs))
        elif self.critic_ism is not None and self.critic_mix is not None:  # set together in __init__
            h = self.critic_mix(torch.cat([h, self.critic_ism(obs[:, self.actor_dim :])], dim=1))
        value = self.critic_head(h).squeeze(-1)
        return logits, value


class CommNetActorCritic(nn.Module):
    """CommNet (Sukhbaatar et al., 2016) over PPO: obs [E*N, obs_dim] (robot-major: world
    e's robots are rows e*N .. e*N+N-1) and links [E, N, N] (links[e, i, j]: robot j's
    message reaches robot i in this decision, `ism_lab/ism/relay.py`) -> (logits [E*N,
    sum(nvec)], value [E*N]).

        h1 = relu(W1 enc(obs_i))                   the first layer, as ActorCritic's
        m_i = tanh(W_m h1_i)                       the message robot i sends (message_size floats)
        c_i = mean of m_j over the j that reach i  zeros when none does (a robot alone)
        h2 = relu(W2 h1_i + W_c c_i)               the second layer reads what it heard
        (further layers), then the policy head and the value head, both on one trunk

    Gradients flow through the mean into the senders' messages: they are learned end to
    end with the PPO loss. Nothing depends on N, so one policy runs with any team size."""

    team = True  # the forward needs a world's whole team at once, and who hears whom

    def __init__(
        self,
        obs_dim: int,
        nvec,
        hidden_units: int = 128,
        num_layers: int = 2,
        encoder: str = "mlp",
        layout: dict | None = None,
        cnn_channels=(16, 32),
        cnn_features: int = 64,
        message_size: int = 16,
    ):
        super().__init__()
        if int(num_layers) < 2:
            raise ValueError("a CommNet needs num_layers >= 2: the second layer reads the messages of the first")
        self.obs_dim = self.actor_dim = int(obs_dim)
        self.nvec = [int(n) for n in nvec]
        self.hidden_units, self.num_layers = int(hidden_units), int(num_layers)
        self.encoder_name = encoder
        self.layout = _plain_layout(layout)
        self.cnn_channels = [int(c) for c in cnn_channels]
        self.cnn_features = int(cnn_features)
        self.message_size = int(message_size)
        self.method = "commnet"
        enc = make_encoder(encoder, self.obs_dim, self.layout, self.cnn_channels, self.cnn_features)
        self.encoder = None if encoder == "mlp" else enc
        self.first = layer_init(nn.Linear(enc.out_dim, hidden_units))
        self.message = layer_init(nn.Linear(hidden_units, self.message_size), std=1.0)
        self.listen = layer_init(nn.Linear(self.message_size, hidden_units), std=1.0)
        self.second = layer_init(nn.Linear(hidden_units, hidden_units))
        self.rest = mlp(hidden_units, hidden_units, num_layers - 2)
        self.actor_head = layer_init(nn.Linear(hidden_units, sum(self.nvec)), std=0.01)
        self.critic_head = layer_init(nn.Linear(hidden_units, 1), std=1.0)

    def spec(self) -> dict:
        return {
            "obs_dim": self.obs_dim,
            "nvec": list(self.nvec),
            "hidden_units": self.hidden_units,
            "num_layers": self.num_layers,
            "shared_trunk": True,
            "encoder": self.encoder_name,
            "layout": self.layout,
            "cnn_channels": list(self.cnn_channels),
            "cnn_features": self.cnn_features,
            "message_size": self.message_size,
            "method": self.method,
        }

    @classmethod
    def from_spec(cls, spec: dict) -> "CommNetActorCritic":
        return cls(
            spec["obs_dim"],
            spec["nvec"],
            spec["hidden_units"],
            spec["num_layers"],
            encoder=spec["encoder"],
            layout=spec.get("layout"),
            cnn_channels=spec["cnn_channels"],
            cnn_features=spec["cnn_features"],
            message_size=spec["message_size"],
        )

    @classmethod
    def for_env(cls, ppo, layout: dict, nvec, method: str = "commnet") -> "CommNetActorCritic":
        return cls(
            observation_size(layout),
            nvec,
            ppo.hidden_units,
            ppo.num_layers,
            encoder=ppo.encoder,
            layout=layout,
            cnn_channels=ppo.cnn_channels,
            cnn_features=ppo.cnn_features,
            message_size=ppo.message_size,
        )

    def sent(self, obs: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """(h1 [B, hidden], the messages [B, message_size]) of every robot in obs [B, obs_dim]."""
        h1 = self.first(obs if self.encoder is None else self.encoder(obs)).relu_()
        return h1, torch.tanh(self.message(h1))

    def trunk(self, obs: torch.Tensor, links: torch.Tensor | None) -> torch.Tensor:
        if links is None:
            raise ValueError("a CommNet acts for a whole team: pass links [worlds, robots, robots] (who hears whom)")
        E, N = links.shape[0], links.shape[1]
        h1, m = self.sent(obs)
        w = links.to(m.dtype)
        heard = torch.bmm(w, m.view(E, N, -1)) / w.sum(-1, keepdim=True).clamp(min=1.0)  # [E, N, message]
        return self.rest((self.second(h1) + self.listen(heard.reshape(E * N, -1))).relu_())

    def logits(self, obs: torch.Tensor, links: torch.Tensor | None = None) -> torch.Tensor:
        return self.actor_head(self.trunk(obs, links))

    def forward(self, obs: torch.Tensor, links: torch.Tensor | None = None) -> tuple[torch.Tensor, torch.Tensor]:
        h = self.trunk(obs, links)
        return self.actor_head(h), self.critic_head(h).squeeze(-1)


# Either network: what make_network and network_from_spec give, and what the trainer,
# the collectors and the benchmarks hold.
Policy = ActorCritic | CommNetActorCritic


def network_class(mode: str | None) -> type[ActorCritic] | type[CommNetActorCritic]:
    """The network class of a method (`ism_lab/methods.py`): messages make a CommNet."""
    return CommNetActorCritic if mode in METHODS and METHODS[mode].messages else ActorCritic


def make_network(ppo, layout: dict, nvec, mode: str) -> Policy:
    """The network that `mode` trains, as the PPOConfig asks, for observations laid out as
    `layout` (`ism_lab.env.observation_layout`)."""
    return network_class(mode).for_env(ppo, layout, nvec, method=mode)


def network_from_spec(spec: dict) -> Policy:
    """Rebuild a network from the spec a checkpoint or policy.pt holds."""
    return network_class(spec.get("method")).from_spec(spec)


def _plain_layout(layout: dict | None) -> dict | None:
    if layout is None:
        return None
    out = {
        "grid": [int(v) for v in layout["grid"]],
        "own": int(layout["own"]),
        "ism": [int(v) for v in layout["ism"]] if layout.get("ism") else None,
    }
    if layout.get("critic_ism"):
        out["critic_ism"] = [int(v) for v in layout["critic_ism"]]
    return out


def check_method(spec: dict, mode: str, what: str, detail: str = "") -> None:
    """Refuse a network of one method where another is asked for, naming both (a
    checkpoint from before methods were recorded is one of local, global and shared: its
    observation size decides)."""
    had = spec.get("method")
    if had is not None and had != mode:
        raise UserError(
            f"{what} holds a {METHODS[had].label if had in METHODS else had} ({had}) policy, not "
            f"{METHODS[mode].label} ({mode}){detail}: a policy runs only in the mode it was trained in"
        )


def same_network(spec_a: dict, spec_b: dict) -> bool:
    """Do two specs describe the same network? (A checkpoint from before encoders
    existed matches the mlp it holds; one from before methods were recorded matches any
    of local, global and shared with its shape.)"""
    a, b = network_from_spec(spec_a).spec(), network_from_spec(spec_b).spec()
    if a["encoder"] == b["encoder"] == "mlp":  # the layout does not shape an mlp
        a["layout"] = b["layout"] = None
    if a["method"] is None or b["method"] is None:
        a["method"] = b["method"] = None
    return a == b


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

    def sample(
        self, logits: torch.Tensor, deterministic: bool = False, generator: torch.Generator | None = None
    ) -> torch.Tensor:
        """Actions [B, branches] (int64). Gumbel-max draws from the torch global RNG, so a
        seeded run samples the same actions, or from `generator` when given (the arena:
        each floor's player has its own, so the same policy on two floors draws the same
        actions whatever else uses the global one); deterministic=True takes each
        branch's mode."""
        logp = self.log_probs(logits)
        if deterministic:
            return logp.argmax(-1)
        return self._gumbel_max(logp, generator)

    @staticmethod
    def _gumbel_max(logp: torch.Tensor, generator: torch.Generator | None = None) -> torch.Tensor:
        u = torch.rand(logp.shape, dtype=logp.dtype, device=logp.device, generator=generator)
        u = u.clamp_(1e-12, 1.0 - 1e-7)
        return (logp - torch.log(-torch.log(u))).argmax(-1)

    def sample_with_log_prob(self, logits: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """(actions, their joint log-probability): what `sample` then `log_prob_entropy`
        give, the same numbers from one log_softmax and without the entropy (acting's)."""
        logp = self.log_probs(logits)
        actions = self._gumbel_max(logp)
        return actions, self._joint(logp, actions)

    @staticmethod
    def _joint(logp: torch.Tensor, actions: torch.Tensor) -> torch.Tensor:
        return logp.gather(-1, actions.unsqueeze(-1)).squeeze(-1).sum(-1)

    def log_prob_entropy(self, logits: torch.Tensor, actions: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """Joint log-probability of `actions` [B, branches] and the summed branch entropy."""
        logp = self.log_probs(logits)
        lp = self._joint(logp, actions)
        entropy = -(logp.exp() * logp).sum((-1, -2))
        return lp, entropy
