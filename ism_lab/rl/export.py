"""ONNX export of a trained policy: observations in, action logits (and each branch's
most likely action) out, with a dynamic batch axis, so any ONNX runtime can drive robots
without torch.

The export holds the policy alone. MAPPO's critic, which also reads ISM-Global, stays
behind: its input `obs` is the local observation, [batch, actor_dim]. A CommNet acts for
a team at once: inputs `obs` [teams, robots, obs_dim] and `links` [teams, robots, robots]
(float, 1 where robot j's message reaches robot i this decision), outputs per robot,
[teams, robots, ...]; both axes are dynamic, so one file runs any team size."""

from __future__ import annotations

import io
import warnings
from pathlib import Path

import torch
from torch import nn

from ism_lab.rl.networks import Policy

OPSET = 17


def _actions(logits: torch.Tensor, nvec) -> torch.Tensor:
    return torch.stack([part.argmax(dim=-1) for part in torch.split(logits, nvec, dim=-1)], dim=-1)


class _Exported(nn.Module):
    """A network's policy with its per-branch argmax: what the ONNX file computes."""

    def __init__(self, net: Policy):
        super().__init__()
        self.net = net
        self.nvec = list(net.nvec)


class OnnxPolicy(_Exported):
    """obs [B, actor_dim] -> (logits [B, sum(nvec)], actions [B, branches] int64: per-branch argmax)."""

    def forward(self, obs: torch.Tensor):
        logits = self.net.logits(obs)
        return logits, _actions(logits, self.nvec)


class OnnxTeamPolicy(_Exported):
    """obs [E, N, obs_dim], links [E, N, N] -> (logits [E, N, sum(nvec)], actions [E, N, branches])."""

    def forward(self, obs: torch.Tensor, links: torch.Tensor):
        E, N = obs.shape[0], obs.shape[1]
        logits = self.net.logits(obs.reshape(E * N, -1), links).reshape(E, N, -1)
        return logits, _actions(logits, self.nvec)


def export_onnx(net: Policy, path: Path, metadata: dict | None = None) -> Path:
    import onnx

    from ism_lab.files import atomic_write_bytes

    module: _Exported
    example: tuple[torch.Tensor, ...]
    if net.team:
        module = OnnxTeamPolicy(net).eval()
        n = 3  # any team size: the axes are dynamic
        example = (torch.zeros(1, n, net.obs_dim), 1.0 - torch.eye(n)[None])
        names = ["obs", "links"]
        axes = {
            "obs": {0: "teams", 1: "robots"},
            "links": {0: "teams", 1: "robots", 2: "robots"},
            "logits": {0: "teams", 1: "robots"},
            "actions": {0: "teams", 1: "robots"},
        }
    else:
        module = OnnxPolicy(net).eval()
        example = (torch.zeros(1, net.actor_dim),)
        names = ["obs"]
        axes = {"obs": {0: "batch"}, "logits": {0: "batch"}, "actions": {0: "batch"}}
    buf = io.BytesIO()
    with warnings.catch_warnings():
        # The TorchScript exporter is deprecated in favour of the dynamo one, which needs
        # the onnxscript package; for a plain MLP both write the same graph.
        warnings.simplefilter("ignore")
        torch.onnx.export(
            module,
            example,
            # the TorchScript exporter (dynamo=False) writes to a file object as well; torch's
            # annotation names only paths
            buf,  # type: ignore[arg-type]
            dynamo=False,
            input_names=names,
            output_names=["logits", "actions"],
            opset_version=OPSET,
            dynamic_axes=axes,
        )
    model = onnx.load_from_string(buf.getvalue())
    for key, value in {
        "nvec": ",".join(map(str, net.nvec)),
        "obs_dim": str(net.actor_dim),
        "method": str(net.method),
        **(metadata or {}),
    }.items():
        entry = model.metadata_props.add()
        entry.key, entry.value = str(key), str(value)
    onnx.checker.check_model(model)
    atomic_write_bytes(Path(path), model.SerializeToString())
    return Path(path)
