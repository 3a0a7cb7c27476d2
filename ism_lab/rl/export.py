"""ONNX export of a trained policy: observations in, action logits (and each branch's
most likely action) out, with a dynamic batch axis, so any ONNX runtime can drive robots
without torch."""

from __future__ import annotations

import io
import warnings
from pathlib import Path

import torch
from torch import nn

from ism_lab.rl.networks import ActorCritic

OPSET = 17


class OnnxPolicy(nn.Module):
    """obs [B, obs_dim] -> (logits [B, sum(nvec)], actions [B, branches] int64: per-branch argmax)."""

    def __init__(self, net: ActorCritic):
        super().__init__()
        self.net = net
        self.nvec = list(net.nvec)

    def forward(self, obs: torch.Tensor):
        logits = self.net(obs)[0]
        actions = torch.stack([part.argmax(dim=-1) for part in torch.split(logits, self.nvec, dim=-1)], dim=-1)
        return logits, actions


def export_onnx(net: ActorCritic, path: Path, metadata: dict | None = None) -> Path:
    import onnx

    from ism_lab.files import atomic_write_bytes

    module = OnnxPolicy(net).eval()
    example = torch.zeros(1, net.obs_dim)
    buf = io.BytesIO()
    with warnings.catch_warnings():
        # The TorchScript exporter is deprecated in favour of the dynamo one, which needs
        # the onnxscript package; for a plain MLP both write the same graph.
        warnings.simplefilter("ignore")
        torch.onnx.export(module, (example,), buf, dynamo=False, input_names=["obs"],
                          output_names=["logits", "actions"], opset_version=OPSET,
                          dynamic_axes={"obs": {0: "batch"}, "logits": {0: "batch"}, "actions": {0: "batch"}})
    model = onnx.load_from_string(buf.getvalue())
    for key, value in {"nvec": ",".join(map(str, net.nvec)), "obs_dim": str(net.obs_dim), **(metadata or {})}.items():
        entry = model.metadata_props.add()
        entry.key, entry.value = str(key), str(value)
    onnx.checker.check_model(model)
    atomic_write_bytes(Path(path), model.SerializeToString())
    return Path(path)
