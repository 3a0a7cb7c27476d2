"""`ism-lab bench pipeline`: for sweeps, which pipeline gets more agent steps per second
out of the whole machine, per two cores: two sync trials side by side, or one async trial
(the learner on one core, its collector on the other)?

Each round runs both, one after the other (the order alternates from round to round, so
a machine that other jobs share slows them alike), every trial in a process of its own,
as a sweep's Ray workers are. The medians decide, and the result is kept for this
machine (`ism_lab/sweep/pipeline_choice.py`), where `ism-lab reproduce` reads it to
choose the pipeline of a sweep that does not set one (`--no-save`: print only).
"""

from __future__ import annotations

import json
import statistics
import subprocess
import sys
from ism_lab.experiment_flags import add_config_arg, add_set_arg


def add_pipeline_bench_args(p) -> None:
    add_config_arg(p)
    p.add_argument("--layout", default=None, help="layout (default: the config's)")
    p.add_argument("--mode", default=None, help="local | global | shared | mappo | commnet (default: the config's)")
    p.add_argument("--robots", type=int, default=None, metavar="N", help="robots per team (default: the config's)")
    p.add_argument(
        "--seconds",
        type=float,
        default=30.0,
        metavar="S",
        help="how long each trial trains, in whole updates (default 30)",
    )
    p.add_argument("--rounds", type=int, default=3, metavar="R", help="rounds of both arms, alternating (default 3)")
    add_set_arg(p, "any config key, e.g. --set ppo.encoder=cnn (repeatable)")
    p.add_argument("--no-save", action="store_true", help="do not keep the result for `ism-lab reproduce`")
    p.add_argument("--json", action="store_true", help="print the result as JSON")


def _trial_argv(args, pipeline: str) -> list[str]:
    argv = [
        sys.executable,
        "-m",
        "ism_lab",
        "bench",
        "train",
        "--json",
        "--seconds",
        str(args.seconds),
        "--set",
        f"ppo.pipeline={pipeline}",
    ]
    for flag in ("config", "layout", "mode", "robots"):
        if getattr(args, flag) is not None:
            argv += [f"--{flag}", str(getattr(args, flag))]
    for item in args.set_items or []:
        argv += ["--set", item]
    return argv


def _side_by_side(argvs: list[list[str]]) -> list[dict]:
    """Start every trial at once, wait for all; their `bench train --json` figures."""
    procs = [subprocess.Popen(a, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True) for a in argvs]
    out = []
    for p in procs:
        stdout, stderr = p.communicate()
        if p.returncode != 0:
            from ism_lab.errors import UserError

            raise UserError(f"a benchmark trial failed (exit {p.returncode}):\n{stderr.strip()[-2000:]}")
        out.append(json.loads(stdout.strip().splitlines()[-1]))
    return out


def run_pipeline_bench(args) -> int:
    from ism_lab.config import load_experiment
    from ism_lab.errors import UserError
    from ism_lab.experiment_flags import experiment_overrides
    from ism_lab.sweep.pipeline_choice import machine_key, write_measurement

    if args.seconds <= 0 or args.rounds < 1:
        raise UserError("--seconds must be positive and --rounds at least 1")
    load_experiment(args.config, overrides=experiment_overrides(args))  # a bad config: one message, now
    arms = {"sync_pair": [_trial_argv(args, "sync")] * 2, "async_one": [_trial_argv(args, "async")]}
    rates: dict[str, list[float]] = {k: [] for k in arms}
    for r in range(args.rounds):
        for name in list(arms) if r % 2 == 0 else list(reversed(arms)):
            rate = sum(t["agent_steps_per_s"] for t in _side_by_side(arms[name]))
            rates[name].append(rate)
            if not args.json:
                print(f"round {r + 1}: {name.replace('_', ' ')}: {rate:,.0f} agent steps/s summed", flush=True)
    sync, async_ = statistics.median(rates["sync_pair"]), statistics.median(rates["async_one"])
    result = {
        "machine": machine_key(),
        "seconds": args.seconds,
        "rounds": args.rounds,
        "sync_pair_steps_per_s": round(sync, 1),
        "async_one_steps_per_s": round(async_, 1),
        "async_over_sync": round(async_ / sync, 3) if sync else None,
        "rates": rates,
        "faster": "async" if async_ > sync else "sync",
    }
    saved = None if args.no_save else write_measurement(result)
    if args.json:
        print(json.dumps({**result, "saved": str(saved) if saved else None}))
    else:
        print(
            f"per two cores: two sync trials side by side {sync:,.0f} agent steps/s, one async trial "
            f"{async_:,.0f} (x{async_ / sync:.2f}; medians of {args.rounds} rounds): {result['faster']} is the "
            "faster for sweeps here" + (f"; kept for `ism-lab reproduce` in {saved}" if saved else "")
        )
    return 0
