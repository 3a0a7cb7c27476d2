"""`ism-lab bench env|train|dashboard`: performance figures (printed, never asserted in tests)."""

from __future__ import annotations


def register(sub) -> None:
    p = sub.add_parser("bench", help="measure simulator, training or dashboard throughput")
    kinds = p.add_subparsers(dest="what", required=True, metavar="WHAT")
    from ism_lab.bench.env import add_env_bench_args, run_env_bench

    env = kinds.add_parser("env", help="simulator: agent decisions per second per mode")
    add_env_bench_args(env)
    env.set_defaults(func=run_env_bench)
    try:
        from ism_lab.bench.train import add_train_bench_args, run_train_bench
    except ModuleNotFoundError:
        return
    train = kinds.add_parser("train", help="end-to-end PPO training: agent steps per second")
    add_train_bench_args(train)
    train.set_defaults(func=run_train_bench)
    from ism_lab.bench.dashboard import add_dashboard_bench_args, run_dashboard_bench

    dash = kinds.add_parser("dashboard", help="training speed of `ism-lab serve` with a viewer connected, vs headless")
    add_dashboard_bench_args(dash)
    dash.set_defaults(func=run_dashboard_bench)
