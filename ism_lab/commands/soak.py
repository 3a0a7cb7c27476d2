"""`ism-lab soak`: a long run of the dashboard with training and browser clients coming
and going; reports memory growth, errors and stalls (exit 1 if any goal is missed)."""

from __future__ import annotations


def register(sub) -> None:
    p = sub.add_parser(
        "soak",
        help="run the dashboard under browser clients for a while: memory, errors, stalls",
        description="A long run of the dashboard with training while headless Chromium clients "
        "connect, act and disconnect. Reports memory growth (server and trainers "
        "apart), errors and stalls, and exits 1 if a goal is missed (over 30 minutes: "
        "under 50 MB of growth, no errors, no stall).",
    )
    p.add_argument("--minutes", type=float, default=30.0, metavar="M", help="how long (default 30)")
    p.add_argument("--clients", type=int, default=3, metavar="N", help="browser clients open at once (default 3)")
    p.add_argument("--config", metavar="YAML", help="dashboard config (default: static_configs/dashboard.yaml)")
    p.add_argument("--experiment", metavar="YAML", help="experiment the trainers use (default: the dashboard's)")
    p.add_argument(
        "--hold",
        type=float,
        default=20.0,
        metavar="S",
        help="seconds a client stays before it disconnects (default 20)",
    )
    # 180 s: in 30-minute runs the server dropped 38 MB at about 140 s and the trainer
    # levelled at about 170 s
    p.add_argument(
        "--warmup",
        type=float,
        default=180.0,
        metavar="S",
        help="seconds of training and client churn before memory is first measured (default 180: "
        "past the first checkpoint and the first minutes' settling)",
    )
    p.add_argument("--json", metavar="FILE", help="also write the report as JSON")
    p.set_defaults(func=run)


def run(args) -> int:
    from ism_lab.bench.soak import run_soak, write_report

    report = run_soak(
        args.minutes * 60,
        clients=args.clients,
        config=args.config,
        experiment=args.experiment,
        hold_s=args.hold,
        warmup_s=args.warmup,
        log=lambda line: print(line, flush=True),
    )
    print(report.summary(), flush=True)
    if args.json:
        write_report(report, args.json)
    growth_ok = report.memory_growth_mb < 50 or args.minutes < 30
    return 0 if report.ok and growth_ok else 1
