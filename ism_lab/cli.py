"""`ism-lab` command line. Each subcommand lives in `ism_lab/commands/<name>.py` and
exposes `register(subparsers)`, which adds its parser and sets `func(args) -> int`."""

from __future__ import annotations

import argparse
import importlib
import sys

from ism_lab import __version__
from ism_lab.errors import UserError

COMMANDS = ["train", "schedule", "eval", "export_onnx", "serve", "reproduce", "compare", "render", "bench", "soak"]

DESCRIPTION = """\
ISM Lab: information sharing for cooperative multi-robot reinforcement learning. A team
of robots learns with PPO to collect packages and clean trash, with the Information
Sharing Matrix (ISM-Global, ISM-Shared) or without it (Local)."""

EPILOG = """\
examples:
  ism-lab serve                                   train and watch in the browser
  ism-lab train --mode shared --run-dir runs/a    headless training into a run folder
  ism-lab eval --run runs/a                       the policy against random and greedy
  ism-lab reproduce --quick                       the paper's sweep and REPORT.md, tiny budget
  ism-lab render --run runs/a --compare greedy --out a.mp4   a video of policies side by side

Run `ism-lab COMMAND --help` for a command's options."""


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="ism-lab", description=DESCRIPTION, epilog=EPILOG, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--version", action="version", version=f"ism-lab {__version__}")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    for name in COMMANDS:
        try:
            module = importlib.import_module(f"ism_lab.commands.{name}")
        except ModuleNotFoundError as exc:
            if exc.name == f"ism_lab.commands.{name}":
                continue  # command not built yet
            raise
        module.register(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return int(args.func(args) or 0)
    except UserError as exc:
        print(f"ism-lab {args.command}: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"ism-lab {args.command}: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
