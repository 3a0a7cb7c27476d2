"""The experiment's command-line flags (--config, --layout, --mode, --robots, --steps,
--seed, --device, --set, and --logger where a command logs runs) and the config
overrides they stand for.

`ism-lab train` and `ism-lab bench train` read the same flags the same way; they live
here, in the data layer, so a benchmark never imports a command.
"""

from __future__ import annotations

import argparse

from ism_lab.errors import UserError
from ism_lab.methods import MODE_CHOICES

# flag -> dotted config key
OVERRIDES = {
    "layout": "layout",
    "mode": "mode",
    "robots": "world.n_robots",
    "steps": "ppo.max_steps",
    "seed": "seed",
    "device": "ppo.device",
    "logger": "log.loggers",
}


SET_HELP = "any config key, e.g. --set ppo.batch_size=512 (repeatable)"


def add_config_arg(p: argparse.ArgumentParser) -> None:
    """`--config YAML`: the experiment file every command and benchmark starts from."""
    p.add_argument(
        "--config", metavar="YAML", help="experiment config (default: static_configs/experiments/default.yaml)"
    )


def add_set_arg(p: argparse.ArgumentParser, help: str = SET_HELP, **kwargs) -> None:
    """`--set KEY=VALUE`, repeatable, into `set_items` (`experiment_overrides` reads it)."""
    p.add_argument("--set", action="append", metavar="KEY=VALUE", dest="set_items", help=help, **kwargs)


def add_experiment_args(p: argparse.ArgumentParser) -> None:
    add_config_arg(p)
    p.add_argument(
        "--layout",
        help="layout: a name (shipped, or in a folder of $ISM_LAB_LAYOUTS) or a layout file (default: the config's)",
    )
    p.add_argument("--mode", help=f"{MODE_CHOICES} (default: the config's)")
    p.add_argument("--robots", type=int, metavar="N", help="robots per team (default: the config's)")
    p.add_argument(
        "--steps",
        type=int,
        metavar="N",
        help="agent steps to train: robot decisions, summed over the team (default: the config's)",
    )
    p.add_argument("--seed", type=int, metavar="S", help="seed of the worlds and the network (default: the config's)")
    p.add_argument("--device", help="auto | cpu | cuda (default: the config's)")
    add_set_arg(p)


def add_logger_arg(p: argparse.ArgumentParser) -> None:
    """`--logger`: repeatable, each taking one or more names, or a comma-separated list."""
    p.add_argument(
        "--logger",
        action="extend",
        nargs="+",
        metavar="NAME",
        help="where runs log besides their folder: tensorboard (the default), csv, wandb, mlflow; "
        "several with --logger csv wandb, --logger csv,wandb or the flag again "
        "(wandb and mlflow: the optional extras; docs/PACKAGE.md)",
    )


def logger_names(given: list[str] | None) -> list[str] | None:
    """The names of `--logger`, checked; None where the flag was not given."""
    from ism_lab.config import LOGGERS

    if given is None:
        return None
    names = [n.strip() for item in given for n in item.split(",") if n.strip()]
    bad = [n for n in names if n not in LOGGERS]
    if bad or not names:
        raise UserError(
            f"unknown logger {bad[0]!r}; use one or more of: {', '.join(LOGGERS)}"
            if bad
            else f"--logger needs a name: {', '.join(LOGGERS)}"
        )
    return list(dict.fromkeys(names))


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
        value = logger_names(getattr(args, flag, None)) if flag == "logger" else getattr(args, flag, None)
        if value is not None:
            out[key] = value
    return out
