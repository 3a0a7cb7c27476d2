"""`ism-lab bench decision`: what one decision costs a robot, per method.

- compute: the multiply-adds of the acting network (every Linear and Conv2d that
  `net.logits` runs, counted by forward hooks on real observations), its parameters, and
  the seconds a batch of robots takes on this machine (one torch thread, sampling
  included). The critic is training's, not the robot's: MAPPO's map-reading critic costs
  a robot nothing, and neither does any method's value head.
- radio: bytes per robot per decision each way (`ism_lab/ism/bandwidth.py`), with the
  items a robot observes counted over the same decisions.

The network is a fresh one of the experiment's shape: its multiply-adds and its time do
not depend on its weights. The simulator's own cost per decision (sensing, the hub) is
`ism-lab bench env`'s.
"""

from __future__ import annotations

import json
import time

import numpy as np

from ism_lab.experiment_flags import add_config_arg, add_set_arg
from ism_lab.config import MODES
from ism_lab.methods import MODE_CHOICES


def add_decision_bench_args(p) -> None:
    add_config_arg(p)
    p.add_argument("--layout", default=None, help="layout (default: the config's)")
    p.add_argument(
        "--modes", nargs="+", default=list(MODES), choices=MODES, metavar="MODE", help=f"{MODE_CHOICES} (default: all)"
    )
    p.add_argument("--robots", type=int, default=4, metavar="N", help="robots per team (default 4)")
    p.add_argument(
        "--envs",
        type=int,
        default=64,
        metavar="N",
        help="worlds acted for at once, as a trainer's batch does (default 64)",
    )
    p.add_argument(
        "--decisions",
        type=int,
        default=50,
        metavar="N",
        help="decisions played (random actions) to collect observations and count items (default 50)",
    )
    add_set_arg(p, "any experiment key, e.g. --set ppo.encoder=mlp (repeatable)")
    p.add_argument("--json", action="store_true", help="one JSON object per mode")


def count_multiply_adds(net, obs, links) -> tuple[int, int]:
    """(multiply-adds, parameters) of the layers that `net.logits(obs, links)` runs."""
    import torch
    from torch import nn

    macs, used = [0], {}

    def linear(module, inputs, output):
        macs[0] += output.numel() * module.in_features
        used[id(module)] = module

    def conv(module, inputs, output):
        kh, kw = module.kernel_size
        macs[0] += output.numel() * (module.in_channels // module.groups) * kh * kw
        used[id(module)] = module

    hooks = [
        m.register_forward_hook(linear if isinstance(m, nn.Linear) else conv)
        for m in net.modules()
        if isinstance(m, (nn.Linear, nn.Conv2d))
    ]
    try:
        with torch.inference_mode():
            net.logits(obs, links)
    finally:
        for h in hooks:
            h.remove()
    params = sum(p.numel() for m in used.values() for p in m.parameters(recurse=False))
    return macs[0], params


def measure_mode(cfg, mode: str, n_envs: int, n_robots: int, decisions: int, seed: int = 0) -> dict:
    import torch

    from ism_lab.env import BatchEnv
    from ism_lab.ism.bandwidth import radio_bytes
    from ism_lab.rl.networks import MultiCategorical, make_network

    env = BatchEnv(
        cfg.world, cfg.ism, layout=cfg.layout, mode=mode, n_envs=n_envs, n_robots=n_robots, seed=seed, comm=cfg.comm
    )
    torch.manual_seed(seed)
    net = make_network(cfg.ppo, env.obs_layout, env.action_nvec, mode).eval()
    dist = MultiCategorical(env.action_nvec)
    rng = np.random.default_rng(seed)
    obs = env.reset()
    batches, items_seen = [], 0
    for _ in range(decisions):
        batches.append((obs, None if env.links is None else env.links.copy()))
        obs, *_ = env.step(rng.integers(0, env.action_nvec, size=(n_envs, n_robots, len(env.action_nvec))))
        seen = env.seen
        assert seen is not None  # every step observes
        items_seen += int(seen["packages"].sum() + seen["trash"].sum())

    def tensors(o, links):
        x = torch.from_numpy(np.ascontiguousarray(o, dtype=np.float32)).reshape(n_envs * n_robots, -1)
        return x, None if links is None or not net.team else torch.from_numpy(np.ascontiguousarray(links))

    robots = n_envs * n_robots
    macs, params = count_multiply_adds(net, *tensors(*batches[0]))
    inputs = [tensors(*b) for b in batches]
    with torch.inference_mode():
        dist.sample(net.logits(*inputs[0]))  # warm-up
        started = time.perf_counter()
        for x, links in inputs:
            dist.sample(net.logits(x, links))
        seconds = (time.perf_counter() - started) / len(inputs)
    radio = radio_bytes(mode, cfg.ism, cfg.ppo.message_size, items_seen / (decisions * robots))
    return {
        "mode": mode,
        "layout": str(cfg.layout),
        "encoder": cfg.ppo.encoder,
        "n_robots": n_robots,
        "batch_robots": robots,
        "obs_dim": env.obs_dim,
        "actor_multiply_adds_per_robot": macs // robots,
        "actor_params": params,
        "actor_us_per_robot": round(seconds / robots * 1e6, 2),
        "items_seen_per_robot": round(items_seen / (decisions * robots), 2),
        "upload_bytes_per_robot": round(radio["upload"], 1),
        "broadcast_bytes_per_robot": round(radio["broadcast"], 1),
    }


def run_decision_bench(args) -> int:
    import torch

    from ism_lab.config import load_experiment, parse_set_option
    from ism_lab.errors import UserError

    for name in ("robots", "envs", "decisions"):
        if getattr(args, name) < 1:
            raise UserError(f"--{name} must be at least 1")
    overrides = parse_set_option(args.set_items)
    if args.layout:
        overrides["layout"] = args.layout
    torch.set_num_threads(1)  # as a robot's single computer, and as the trainers act
    rows = []
    for mode in args.modes:
        cfg = load_experiment(args.config, {**overrides, "mode": mode})
        row = measure_mode(cfg, mode, args.envs, args.robots, args.decisions)
        rows.append(row)
        if args.json:
            print(json.dumps(row), flush=True)
            continue
        print(
            f"{mode:>8}: actor {row['actor_multiply_adds_per_robot']:>9,} multiply-adds "
            f"({row['actor_params']:>7,} parameters), {row['actor_us_per_robot']:6.1f} us per robot "
            f"(a batch of {row['batch_robots']}, 1 thread); radio: up {row['upload_bytes_per_robot']:g} B, "
            f"down {row['broadcast_bytes_per_robot']:g} B per robot per decision",
            flush=True,
        )
    if not args.json and rows:
        seen = ", ".join(f"{r['mode']} {r['items_seen_per_robot']:g}" for r in rows)
        print(
            f"({rows[0]['layout']}, {rows[0]['encoder']} encoder, {args.robots} robots; items a robot "
            f"observes per decision, random actions: {seen})"
        )
    return 0
