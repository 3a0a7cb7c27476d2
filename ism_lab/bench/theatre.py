"""`ism-lab bench render` and `ism-lab bench catalog`: how fast the theatre films and
lists (printed, never asserted in tests).

render: policies played and filmed for --decisions decisions with one floor and with
two (or the floor counts asked for), the whole of `ism-lab render` but the loading, and
the same play without drawing, so the figure says where the time goes.

catalog: a sweep output folder of --runs run folders (copies of one run's small files,
each with a policy.pt that is not even a torch file: the catalog never opens one) listed
with `theatre.catalog.scan`: the process's first call (building pydantic's validators
included), a cold scan (every config.yaml parsed) and a rescan (the catalog keeps what
it parsed of files that have not changed since), medians of five.
"""

from __future__ import annotations

import json
import statistics
import tempfile
import time
from pathlib import Path


def add_render_bench_args(p) -> None:
    p.add_argument(
        "--runs",
        nargs="+",
        default=["greedy", "random"],
        metavar="PATH",
        help="the policies, floor by floor: run folders, random or greedy (default: greedy random)",
    )
    p.add_argument(
        "--floors",
        nargs="+",
        type=int,
        default=[1, 2],
        metavar="K",
        help="floor counts to measure, each with the first K of --runs (default 1 2)",
    )
    p.add_argument("--decisions", type=int, default=1000, metavar="N", help="decisions per film (default 1000)")
    p.add_argument("--format", choices=("mp4", "gif"), default="mp4", help="video format (default mp4)")
    p.add_argument("--ism", action="store_true", help="draw the ISM layers beside each floor too")
    p.add_argument("--layout", help="layout to play on (default: the policies' own)")
    p.add_argument("--json", action="store_true", help="one JSON object per line")


def run_render_bench(args) -> int:
    import torch

    from ism_lab.errors import UserError
    from ism_lab.theatre.arena import Arena
    from ism_lab.theatre.film import check_decisions, film_arena
    from ism_lab.theatre.players import player_for

    check_decisions(args.decisions)
    if any(not 1 <= k <= min(4, len(args.runs)) for k in args.floors):
        raise UserError(f"--floors must be between 1 and the number of --runs ({len(args.runs)}, at most 4)")
    torch.set_num_threads(1)  # as `ism-lab render` runs
    players = [player_for(text) for text in args.runs]

    def arena(k):
        return Arena(players[:k], layout=args.layout, seed=0)

    with tempfile.TemporaryDirectory(prefix="ism-lab-bench-render-") as tmp:
        for k in args.floors:
            a = arena(k)
            t0 = time.perf_counter()
            a.run(args.decisions)
            play_s = time.perf_counter() - t0
            path = Path(tmp) / f"bench_{k}.{args.format}"
            t0 = time.perf_counter()
            film_arena(path, arena(k), args.decisions, ism=args.ism)
            film_s = time.perf_counter() - t0
            row = {
                "floors": k,
                "decisions": args.decisions,
                "format": args.format,
                "ism": args.ism,
                "film_s": round(film_s, 2),
                "play_only_s": round(play_s, 2),
                "decisions_per_s": round(args.decisions / film_s, 1),
                "mb": round(path.stat().st_size / 1e6, 2),
                "policies": [p.name for p in players[:k]],
            }
            if args.json:
                print(json.dumps(row), flush=True)
            else:
                print(
                    f"render {k} floor(s) ({', '.join(row['policies'])}), {args.decisions} decisions to "
                    f"{args.format}{' with the ISM' if args.ism else ''}: {film_s:.1f} s "
                    f"({row['decisions_per_s']:.0f} decisions/s; playing alone {play_s:.1f} s), "
                    f"{row['mb']:.2f} MB",
                    flush=True,
                )
    return 0


def add_catalog_bench_args(p) -> None:
    p.add_argument("--runs", type=int, default=45, metavar="N", help="run folders in the generated sweep (default 45)")
    p.add_argument(
        "--from",
        dest="source",
        metavar="RUN",
        help="a run folder whose small files are copied (default: generated from default.yaml)",
    )
    p.add_argument("--json", action="store_true", help="one JSON object")


def _generated_run(folder: Path) -> None:
    import yaml

    from ism_lab.config import load_experiment

    cfg = load_experiment()
    folder.mkdir(parents=True)
    (folder / "config.yaml").write_text(yaml.safe_dump(cfg.model_dump(mode="json"), sort_keys=False))
    (folder / "summary.json").write_text(
        json.dumps(
            {"status": "completed", "steps": 2_500_000, "final_avg_reward": 12.5, "best_avg_reward": 14.0}, indent=2
        )
    )
    rows = [
        {"policy": "trained", "actions": a, "n_robots": n, "steps": 50_000, "episode_reward": 10.0 + n}
        for n in (3, 4, 5)
        for a in ("deterministic", "sampled")
    ]
    (folder / "eval.json").write_text(json.dumps({"spec": {"seed": 100000}, "rows": rows}, indent=1))


def run_catalog_bench(args) -> int:
    import shutil

    from ism_lab.errors import UserError
    from ism_lab.theatre import catalog
    from ism_lab.theatre.catalog import scan

    if args.runs < 1:
        raise UserError(f"--runs must be at least 1 (got {args.runs})")
    with tempfile.TemporaryDirectory(prefix="ism-lab-bench-catalog-") as tmp:
        out = Path(tmp) / "sweep"
        (out / "runs").mkdir(parents=True)
        (out / "sweep.json").write_text(json.dumps({"name": "bench", "sweep": {"report": {"actions": "sampled"}}}))
        template = Path(tmp) / "template"
        if args.source:
            template.mkdir()
            for name in ("config.yaml", "summary.json", "eval.json"):
                if (Path(args.source) / name).is_file():
                    shutil.copy(Path(args.source) / name, template / name)
        else:
            _generated_run(template)
        for k in range(args.runs):
            shutil.copytree(template, out / "runs" / f"run_{k:03d}")
            (out / "runs" / f"run_{k:03d}" / "policy.pt").write_bytes(b"never read")
        t0 = time.perf_counter()
        first = scan([out])
        first_s = time.perf_counter() - t0
        cold, rescan = [], []
        for _ in range(5):
            catalog._CONFIGS.clear()  # every config.yaml parsed again, as a new session does
            t0 = time.perf_counter()
            scan([out])
            cold.append(time.perf_counter() - t0)
            t0 = time.perf_counter()
            scan([out])  # unchanged files: their configs as read before
            rescan.append(time.perf_counter() - t0)
    row = {
        "runs": args.runs,
        "entries": len(first),
        "first_s": round(first_s, 4),
        "cold_median_s": round(statistics.median(cold), 4),
        "rescan_median_s": round(statistics.median(rescan), 4),
    }
    if args.json:
        print(json.dumps(row))
    else:
        print(
            f"catalog of a sweep of {args.runs} runs ({len(first)} entries with random and greedy): first "
            f"{first_s * 1000:.0f} ms (the process's first validation included), then "
            f"{row['cold_median_s'] * 1000:.0f} ms reading every file, {row['rescan_median_s'] * 1000:.0f} ms "
            "rescanning unchanged ones (medians of 5)"
        )
    return 0
