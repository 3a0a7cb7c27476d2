"""The machine's limit for a training config: how many agent steps per second it could
train if every multiply-add of acting and of the update ran at the rate this core
measures for a matmul (and, closer to what the kernels reach, at the rate it measures
for the network's own layer shapes).

    layers(cfg)          the network's Linear and Conv2d layers, with their input shapes
                         and multiply-adds for one sample (forward), counted by hooks
    macs_per_step(cfg)   multiply-adds per agent step: acting (one forward per decision)
                         and the update (num_epoch x forward + backward per sample)
    matmul_rate(threads) GMAC/s of a 1024 x 1024 x 1024 float32 matmul on `threads` threads
                         (one thread: in its CPU time; more: in wall time)
    layer_rates(cfg)     GMAC/s of each layer's forward and of its forward + backward at
                         the update's minibatch shape, one thread
    limit(cfg)           all of it, as the numbers `bench train` and `bench profile` print

The backward of a layer costs two of its forwards (the weights' gradient and the input's),
one where its input needs no gradient (the first layer on the observation). The
counts are exact for these layers; the elementwise work (ReLU, the distribution, Adam)
is not counted: it is what the measured figure spends beyond the limit.
"""

from __future__ import annotations

import functools
import os
from collections.abc import Callable
import time
from dataclasses import dataclass
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    import torch
    from torch import nn


@dataclass
class Layer:
    name: str  # the module's path in the network, e.g. actor_encoder.grid.0
    kind: str  # "linear" or "conv"
    shape: tuple  # the input of one sample (C, H, W) or (features,)
    macs: int  # multiply-adds of its forward for one sample
    input_grad: bool  # whether its backward computes the input's gradient
    module: nn.Linear | nn.Conv2d


def _net_and_input(cfg, batch: int):
    import torch

    from ism_lab.env import ACTION_NVEC, observation_layout, observation_size
    from ism_lab.rl.networks import make_network

    layout = observation_layout(cfg.world, cfg.ism, cfg.mode)
    net = make_network(cfg.ppo, layout, ACTION_NVEC, cfg.mode)
    n = cfg.world.n_robots
    worlds = max(1, batch // n)
    obs = torch.zeros(worlds * n, observation_size(layout))
    links = torch.ones(worlds, n, n, dtype=torch.bool) if net.team else None
    return net, obs, links


def layers(cfg) -> list[Layer]:
    """Every Linear and Conv2d the network's training forward runs (policy and value)."""
    import torch
    from torch import nn

    net, obs, links = _net_and_input(cfg, 64)
    names = {id(m): name for name, m in net.named_modules()}
    found: list[Layer] = []

    def hook(module, inputs, output):
        x = inputs[0]
        if isinstance(module, nn.Linear):
            kind, per = "linear", module.in_features
        else:
            kh, kw = module.kernel_size
            kind, per = "conv", (module.in_channels // module.groups) * kh * kw
        found.append(
            Layer(names[id(module)], kind, tuple(x.shape[1:]), output[0].numel() * per, bool(x.requires_grad), module)
        )

    hooks = [m.register_forward_hook(hook) for m in net.modules() if isinstance(m, (nn.Linear, nn.Conv2d))]
    try:
        with torch.enable_grad():
            net(obs, links)
    finally:
        for h in hooks:
            h.remove()
    return found


def macs_per_step(cfg) -> dict:
    """Multiply-adds per agent step: acting's forward, the update's num_epoch x (forward +
    backward) over every sample, and their sum."""
    found = layers(cfg)
    forward = sum(layer.macs for layer in found)
    backward = sum(layer.macs * (2 if layer.input_grad else 1) for layer in found)
    update = cfg.ppo.num_epoch * (forward + backward)
    return {"acting": forward, "update": update, "total": forward + update}


def _best_seconds(fn, repeats: int, rounds: int = 5) -> float:
    """Best of `rounds`, in this thread's CPU time: on one thread that is the core's own
    speed, which other jobs on the machine move far less than they move wall time."""
    fn()
    best = float("inf")
    for _ in range(rounds):
        t0 = time.thread_time()
        for _ in range(repeats):
            fn()
        best = min(best, (time.thread_time() - t0) / repeats)
    return best


def cores() -> int:
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:
        return os.cpu_count() or 1


_MATMUL = """
import sys, time, torch
threads, n = int(sys.argv[1]), int(sys.argv[2])
torch.set_num_threads(threads)
clock = time.thread_time if threads == 1 else time.perf_counter   # one thread: its CPU time
a, b, out = torch.randn(n, n), torch.randn(n, n), torch.empty(n, n)
torch.mm(a, b, out=out)
best = float("inf")
for _ in range(5):
    t0 = clock()
    for _ in range(3):
        torch.mm(a, b, out=out)
    best = min(best, (clock() - t0) / 3)
print(n ** 3 / best / 1e9)
"""


@functools.lru_cache(maxsize=None)
def matmul_rate(threads: int, n: int = 1024) -> float:
    """GMAC/s of an n x n x n float32 matmul on `threads` torch threads (best of 5), in a
    process of its own: a pool of OpenMP threads started here would stay behind and
    spin beside the training this process measures next."""
    import subprocess
    import sys

    done = subprocess.run(
        [sys.executable, "-c", _MATMUL, str(threads), str(n)], capture_output=True, text=True, check=True
    )
    return float(done.stdout.strip().splitlines()[-1])


def layer_rates(cfg) -> list[dict]:
    """Each layer's GMAC/s at the update's minibatch (forward, and forward + backward), on
    one thread, by itself: what the kernels reach for these shapes on this core."""
    import torch
    import torch.nn.functional as F

    before = torch.get_num_threads()
    torch.set_num_threads(1)
    batch = cfg.ppo.batch_size
    out = []
    try:
        for layer in layers(cfg):
            m = layer.module
            x = (torch.rand(batch, *layer.shape) < 0.1).float().requires_grad_(layer.input_grad)
            assert m.bias is not None  # every layer of the networks has one (networks.layer_init)
            w, b = m.weight.detach().clone().requires_grad_(), m.bias.detach().clone().requires_grad_()
            fwd: Callable[[], torch.Tensor]
            if layer.kind == "conv":

                def conv(x=x, w=w, b=b, m=m):
                    return F.conv2d(x, w, b, m.stride, m.padding)

                fwd = conv
            else:

                def linear(x=x, w=w, b=b):
                    return F.linear(x, w, b)

                fwd = linear

            grad = torch.ones_like(fwd())

            def both(fwd=fwd, grad=grad):
                fwd().backward(grad)

            with torch.no_grad():
                f = _best_seconds(fwd, 5)
            fb = _best_seconds(both, 3)
            macs = layer.macs * batch
            macs_fb = macs * (3 if layer.input_grad else 2)
            out.append(
                {
                    "layer": layer.name,
                    "kind": layer.kind,
                    "shape": list(layer.shape),
                    "out": _out_shape(m, layer),
                    "macs": layer.macs,
                    "forward_gmacs": macs / f / 1e9,
                    "train_gmacs": macs_fb / fb / 1e9,
                    "train_seconds_per_sample": fb / batch,
                }
            )
    finally:
        torch.set_num_threads(before)
    return out


def _out_shape(m, layer: Layer) -> str:
    if layer.kind == "linear":
        return f"{m.in_features}->{m.out_features}"
    k, s = m.kernel_size[0], m.stride[0]
    c, h, w = layer.shape
    return f"{c}x{h}x{w}->{m.out_channels} ({k}x{k}" + (f"/{s})" if s != 1 else ")")


def limit(cfg, with_layers: bool = False) -> dict:
    """Agent steps/s if every multiply-add ran at the measured matmul rate, on one core and
    on all of them (and, with_layers, at each layer's own measured rate, one core)."""
    macs = macs_per_step(cfg)
    n = cores()
    one, every = matmul_rate(1), matmul_rate(n)
    out = {
        "macs_acting": macs["acting"],
        "macs_update": macs["update"],
        "macs_per_step": macs["total"],
        "matmul_gmacs_1": round(one, 2),
        f"matmul_gmacs_{n}": round(every, 2),
        "cores": n,
        "limit_1_core": round(one * 1e9 / macs["total"]),
        "limit_all_cores": round(every * 1e9 / macs["total"]),
    }
    if with_layers:
        rates = layer_rates(cfg)
        # acting at the forward rates, the update at the forward + backward rates
        seconds = sum(r["macs"] / (r["forward_gmacs"] * 1e9) for r in rates) + cfg.ppo.num_epoch * sum(
            r["train_seconds_per_sample"] for r in rates
        )
        out["layers"] = rates
        out["limit_layers_1_core"] = round(1.0 / seconds)
    return out


def limit_text(lim: dict) -> str:
    return (
        f"limit {lim['limit_1_core']:,} agent steps/s on 1 core, {lim['limit_all_cores']:,} on {lim['cores']} "
        f"(matmul rate; {lim['macs_per_step'] / 1e6:.2f} M multiply-adds per agent step)"
    )
