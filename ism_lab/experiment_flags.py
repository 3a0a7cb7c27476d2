"""The experiment's command-line flags (--config, --layout, --mode, --robots, --steps,
--seed, --device, --set) and the config overrides they stand for.

`ism-lab train` and `ism-lab bench train` read the same flags the same way; they live
here, in the data layer, so a benchmark never imports a command.
"""

from __future__ import annotations

import argparse

from ism_lab.errors import UserError

# flag -> dotted config key
OVERRIDES = {"layout": "layout", "mode": "mode", "robots": "world.n_robots", "steps": "ppo.max_steps",
             "seed": "seed", "device": "ppo.device"}


def add_experiment_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("--config", metavar="YAML", help="experiment config (default: static_configs/experiments/default.yaml)")
    p.add_argument("--layout", help="layout: a name (shipped, or in a folder of $ISM_LAB_LAYOUTS) or a layout file "
                   "(default: the config's)")
    p.add_argument("--mode", help="local | global | shared | mappo | commnet (default: the config's)")
    p.add_argument("--robots", type=int, metavar="N", help="robots per team (default: the config's)")
    p.add_argument("--steps", type=int, metavar="N",
                   help="agent steps to train: robot decisions, summed over the team (default: the config's)")
    p.add_argument("--seed", type=int, metavar="S", help="seed of the worlds and the network (default: the config's)")
    p.add_argument("--device", help="auto | cpu | cuda (default: the config's)")
    p.add_argument("--set", action="append", metavar="KEY=VALUE", dest="set_items",
                   help="any config key, e.g. --set ppo.batch_size=512 (repeatable)")


def experiment_overrides(args) -> dict:
    """Dotted config keys for the flags that were given (a parser without some of the
    flags, like `bench train`'s, simply has none of them)."""
    from ism_lab.config import MODES, parse_set_option  # here, not on top: `ism-lab --help` stays quick

    mode, device = getattr(args, "mode", None), getattr(args, "device", None)
    if mode is not None and mode not in MODES:
        raise UserError(f"unknown mode {mode!r}; use one of: {', '.join(MODES)}")
    if device is not None and device not in ("auto", "cpu", "cuda"):
        raise UserError(f"unknown device {device!r}; use auto, cpu or cuda")
    for flag in ("robots", "steps"):
        value = getattr(args, flag, None)
        if value is not None and value < 1:
            raise UserError(f"--{flag} must be at least 1 (got {value})")
    out = parse_set_option(getattr(args, "set_items", None))
    for flag, key in OVERRIDES.items():
        value = getattr(args, flag, None)
        if value is not None:
            out[key] = value
    return out
