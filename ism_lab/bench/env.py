"""`ism-lab bench env`: agent decisions per second of the batch simulator with random
actions, per observation mode, using one batch of worlds per process."""

from __future__ import annotations

import json
import multiprocessing as mp
import os
import resource
import time

import numpy as np

from ism_lab.config import MODES, load_experiment


def _worker(args) -> dict:
    config, overrides, layout, mode, n_envs, n_robots, seconds, seed = args
    from ism_lab.env import BatchEnv

    cfg = load_experiment(config, overrides)
    env = BatchEnv(cfg.world, cfg.ism, layout=layout, mode=mode, n_envs=n_envs, n_robots=n_robots, seed=seed,
                   comm=cfg.comm)
    rng = np.random.default_rng(seed)
    # Pre-drawn actions: the benchmark measures the simulator, not the random generator.
    actions = rng.integers(0, env.action_nvec, size=(64, n_envs, n_robots, 4))
    env.reset()
    for i in range(5):
        env.step(actions[i])
    steps, start = 0, time.perf_counter()
    while time.perf_counter() - start < seconds:
        env.step(actions[steps % 64])
        steps += 1
    elapsed = time.perf_counter() - start
    return {"decisions": steps * n_envs * n_robots, "elapsed": elapsed,
            "peak_rss_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024}


def add_env_bench_args(p) -> None:
    p.add_argument("--config", default=None, help="experiment YAML (default: static_configs/experiments/default.yaml)")
    p.add_argument("--layout", default="office")
    p.add_argument("--modes", nargs="+", default=list(MODES), choices=MODES)
    p.add_argument("--envs", type=int, default=256, help="worlds per process")
    p.add_argument("--robots", type=int, default=4)
    p.add_argument("--procs", type=int, default=os.cpu_count() or 1, help="processes (one batch each)")
    p.add_argument("--seconds", type=float, default=5.0)
    p.add_argument("--set", action="append", metavar="KEY=VALUE", dest="set_items",
                   help="any experiment key, e.g. --set comm.drop=0.5 --set comm.delay=5 (repeatable)")
    p.add_argument("--json", action="store_true", help="one JSON object per line")


def run_env_bench(args) -> int:
    from ism_lab.errors import UserError

    for name, low in (("--envs", 1), ("--robots", 1), ("--procs", 1)):
        if getattr(args, name[2:]) < low:
            raise UserError(f"{name} must be at least {low}")
    if args.seconds <= 0:
        raise UserError("--seconds must be positive")
    from ism_lab.config import parse_set_option

    overrides = parse_set_option(args.set_items)
    load_experiment(args.config, {**overrides, "layout": args.layout})  # fail fast on bad config/layout
    ctx = mp.get_context("fork")
    for mode in args.modes:
        jobs = [(args.config, overrides, args.layout, mode, args.envs, args.robots, args.seconds, 1000 + i)
                for i in range(args.procs)]
        if args.procs == 1:
            results = [_worker(jobs[0])]
        else:
            with ctx.Pool(args.procs) as pool:
                results = pool.map(_worker, jobs)
        rate = sum(r["decisions"] / r["elapsed"] for r in results)
        row = {"mode": mode, "layout": args.layout, "n_envs": args.envs, "n_robots": args.robots,
               "procs": args.procs, "agent_steps_per_s": round(rate),
               "peak_rss_mb_per_proc": round(max(r["peak_rss_mb"] for r in results), 1)}
        if args.json:
            print(json.dumps(row), flush=True)
        else:
            print(f"{mode:>7}: {rate:>10,.0f} agent decisions/s  ({args.procs} proc x {args.envs} worlds x "
                  f"{args.robots} robots, {args.layout}; peak memory {row['peak_rss_mb_per_proc']:.0f} MB/proc)",
                  flush=True)
    return 0
