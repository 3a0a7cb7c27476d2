"""`ism-lab eval --run runs/NAME --robots 3 4 5 --steps 50000`: the trained policy
(deterministic and sampled actions) next to the random and greedy baselines, per team
size. Steps are team decision steps (each robot decides that many times), so every team
size gets the same simulated time."""

from __future__ import annotations

import argparse
import json
import sys

DESCRIPTION = """\
Evaluate a run's policy, with deterministic and with sampled actions, beside the random
and greedy baselines, for each team size. Steps are team decision steps (every robot
decides that many times), so each team size gets the same simulated time, on the same
worlds for every policy."""


def register(sub) -> None:
    p = sub.add_parser(
        "eval",
        help="evaluate a trained policy against random and greedy baselines",
        description=DESCRIPTION,
        formatter_class=argparse.RawDescriptionHelpFormatter,
        epilog="example:\n  ism-lab eval --run runs/open_shared --robots 3 4 5 --steps 50000 --json",
    )
    p.add_argument(
        "--run", required=True, metavar="DIR", help="the run folder to evaluate: any path, or a bare name under runs/"
    )
    p.add_argument("--robots", type=int, nargs="+", default=[3, 4, 5], metavar="N", help="team sizes (default 3 4 5)")
    p.add_argument(
        "--steps", type=int, default=50_000, metavar="N", help="team decision steps per team size (default 50000)"
    )
    p.add_argument("--layout", help="layout to evaluate on (default: the run's)")
    p.add_argument("--seed", type=int, default=0, metavar="S", help="seed of the worlds (default 0)")
    p.add_argument(
        "--envs", type=int, default=10, metavar="N", help="parallel worlds the steps are spread over (default 10)"
    )
    p.add_argument("--no-baselines", action="store_true", help="only the trained policy")
    p.add_argument("--json", action="store_true", help="one JSON object per line instead of a table")
    p.set_defaults(func=run_eval)


def run_eval(args) -> int:
    from ism_lab.errors import UserError
    from ism_lab.rl.evaluate import evaluate_run, format_table

    if args.steps < 1 or args.envs < 1 or any(n < 1 for n in args.robots):
        raise UserError("--steps, --envs and --robots must be at least 1")
    for note in relay_notes_of(args.run):
        print(f"ism-lab eval: note: {note}", file=sys.stderr)
    rows = []
    for row in evaluate_run(
        args.run,
        robots=args.robots,
        steps=args.steps,
        layout=args.layout,
        seed=args.seed,
        n_envs=args.envs,
        baselines=() if args.no_baselines else ("random", "greedy"),
    ):
        rows.append(row)
        if args.json:
            print(json.dumps(row), flush=True)
    if not args.json:
        print(format_table(rows))
    sys.stdout.flush()
    return 0


def relay_notes_of(run_arg) -> list[str]:
    """For a CommNet run: the settings of its network (`comm`) that CommNet honours otherwise
    than ISM-Shared's hub (late messages are lost, ...; `ism_lab/ism/relay.py`)."""
    from ism_lab.config import ExperimentConfig, validate_section
    from ism_lab.ism.relay import relay_notes
    from ism_lab.methods import METHODS
    from ism_lab.rl.runs import RunDir

    run = RunDir.from_cli(run_arg)
    if not run.config_path.is_file():
        return []  # evaluate_run says what is missing
    cfg = validate_section(ExperimentConfig, run.read_config(), str(run.config_path))
    return relay_notes(cfg.comm) if METHODS[cfg.mode].messages else []
