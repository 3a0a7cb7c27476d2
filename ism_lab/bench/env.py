"""`ism-lab bench env`: agent decisions per second of the batch simulator with random
actions, per observation mode, using one batch of worlds per process; with `--peer`,
a peer simulator measured the same way in the same run (`ism_lab.bench.peers`)."""

from __future__ import annotations

import json
import multiprocessing as mp
import os
import time

import numpy as np

from ism_lab.experiment_flags import add_config_arg, add_set_arg
from ism_lab.bench.timing import time_steps
from ism_lab.config import MODES, load_experiment
from ism_lab.methods import MODE_CHOICES


def _worker(args) -> dict:
    config, overrides, layout, mode, n_envs, n_robots, seconds, seed = args
    from ism_lab.env import BatchEnv

    cfg = load_experiment(config, overrides)
    env = BatchEnv(
        cfg.world, cfg.ism, layout=layout, mode=mode, n_envs=n_envs, n_robots=n_robots, seed=seed, comm=cfg.comm
    )
    rng = np.random.default_rng(seed)
    actions = rng.integers(0, env.action_nvec, size=(64, n_envs, n_robots, 4))
    env.reset()
    return time_steps(env.step, actions, seconds, n_envs * n_robots)


def add_env_bench_args(p) -> None:
    from ism_lab.bench.peers import PEERS

    add_config_arg(p)
    p.add_argument("--layout", default="office", help="layout name or file (default office)")
    p.add_argument(
        "--modes", nargs="+", default=list(MODES), choices=MODES, metavar="MODE", help=f"{MODE_CHOICES} (default: all)"
    )
    p.add_argument("--envs", type=int, default=256, metavar="N", help="worlds per process (default 256)")
    p.add_argument("--robots", type=int, default=4, metavar="N", help="robots per world (default 4)")
    p.add_argument(
        "--procs",
        type=int,
        default=os.cpu_count() or 1,
        metavar="N",
        help="processes, one batch of worlds each (default: one per core)",
    )
    p.add_argument("--seconds", type=float, default=5.0, metavar="S", help="measured time per mode (default 5)")
    p.add_argument(
        "--peer",
        choices=PEERS,
        help="also measure a peer simulator the same way and print the ratio: vmas (VMAS's "
        'discovery scenario; needs pip install -e ".[peers]")',
    )
    add_set_arg(p, "any experiment key, e.g. --set comm.drop=0.5 --set comm.delay=5 (repeatable)")
    p.add_argument("--json", action="store_true", help="one JSON object per line")


def _measure(worker, jobs: list, procs: int) -> list[dict]:
    if procs == 1:
        return [worker(jobs[0])]
    with mp.get_context("fork").Pool(procs) as pool:
        return pool.map(worker, jobs)


def run_env_bench(args) -> int:
    from ism_lab.errors import UserError

    for name, low in (("--envs", 1), ("--robots", 1), ("--procs", 1)):
        if getattr(args, name[2:]) < low:
            raise UserError(f"{name} must be at least {low}")
    if args.seconds <= 0:
        raise UserError("--seconds must be positive")
    from ism_lab.config import parse_set_option

    overrides = parse_set_option(args.set_items)
    # fail fast on a bad config or layout; loading a layout checks it (a flood fill over a
    # raster of the floor), which is what a world's or a dashboard's start waits for
    started = time.perf_counter()
    load_experiment(args.config, {**overrides, "layout": args.layout})
    load_s = time.perf_counter() - started
    peer_version = None
    if args.peer:
        from ism_lab.bench import peers

        peer_version = peers.require(args.peer)  # before anything is measured
    ours = {}
    for mode in args.modes:
        jobs = [
            (args.config, overrides, args.layout, mode, args.envs, args.robots, args.seconds, 1000 + i)
            for i in range(args.procs)
        ]
        results = _measure(_worker, jobs, args.procs)
        rate = sum(r["decisions"] / r["elapsed"] for r in results)
        ours[mode] = rate
        row = {
            "mode": mode,
            "layout": args.layout,
            "n_envs": args.envs,
            "n_robots": args.robots,
            "procs": args.procs,
            "agent_steps_per_s": round(rate),
            "peak_rss_mb_per_proc": round(max(r["peak_rss_mb"] for r in results), 1),
            "config_and_layout_load_s": round(load_s, 3),
        }
        if args.json:
            print(json.dumps(row), flush=True)
        else:
            print(
                f"{mode:>7}: {rate:>10,.0f} agent decisions/s  ({args.procs} proc x {args.envs} worlds x "
                f"{args.robots} robots, {args.layout}; peak memory {row['peak_rss_mb_per_proc']:.0f} MB/proc)",
                flush=True,
            )
    if not args.json:
        print(f"config and layout {args.layout} loaded and checked in {load_s:.2f} s", flush=True)
    if args.peer:
        assert peer_version is not None  # found when the peer was imported above
        _peer_bench(args, peer_version, ours)
    return 0


def _peer_bench(args, version: str, ours: dict[str, float]) -> None:
    """The peer on the same processes, worlds per process, team size and time; then
    both figures side by side as a ratio."""
    from ism_lab.bench import peers

    jobs = [(args.envs, args.robots, args.seconds, 1000 + i) for i in range(args.procs)]
    results = _measure(peers.WORKERS[args.peer], jobs, args.procs)
    rate = sum(r["decisions"] / r["elapsed"] for r in results)
    ratios = {mode: round(ours_rate / rate, 2) for mode, ours_rate in ours.items()}
    row = {
        "peer": args.peer,
        "version": version,
        "scenario": peers.SCENARIO[args.peer],
        "n_envs": args.envs,
        "n_agents": args.robots,
        "procs": args.procs,
        "torch_threads_per_proc": 1,
        "agent_steps_per_s": round(rate),
        "peak_rss_mb_per_proc": round(max(r["peak_rss_mb"] for r in results), 1),
        "ours_agent_steps_per_s": {mode: round(v) for mode, v in ours.items()},
        "ours_over_peer": ratios,
    }
    if args.json:
        print(json.dumps(row), flush=True)
        return
    print(
        f"{args.peer:>7}: {rate:>10,.0f} agent steps/s      ({args.peer.upper()} {version} "
        f"{peers.SCENARIO[args.peer]}, {args.procs} proc x {args.envs} worlds x {args.robots} agents, "
        f"1 torch thread each; peak memory {row['peak_rss_mb_per_proc']:.0f} MB/proc)",
        flush=True,
    )
    print(f"ours / {args.peer}: " + ", ".join(f"{mode} {ratio:,.1f}x" for mode, ratio in ratios.items()), flush=True)
