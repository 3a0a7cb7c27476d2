"""`ism-lab bench env|train|pipeline|decision|dashboard|benchmarl|render|catalog`: performance figures (printed,
never asserted in tests)."""

from __future__ import annotations


def register(sub) -> None:
    p = sub.add_parser(
        "bench",
        help="measure the simulator, training or the dashboard (figures, printed)",
        description="Performance figures of this machine, printed (no test asserts a speed).",
    )
    kinds = p.add_subparsers(dest="what", required=True, metavar="WHAT")
    from ism_lab.bench.benchmarl_mappo import add_benchmarl_bench_args, run_benchmarl_bench
    from ism_lab.bench.dashboard import add_dashboard_bench_args, run_dashboard_bench
    from ism_lab.bench.decision import add_decision_bench_args, run_decision_bench
    from ism_lab.bench.env import add_env_bench_args, run_env_bench
    from ism_lab.bench.pipeline import add_pipeline_bench_args, run_pipeline_bench
    from ism_lab.bench.theatre import add_catalog_bench_args, add_render_bench_args, run_catalog_bench, run_render_bench
    from ism_lab.bench.train import add_train_bench_args, run_train_bench

    # one row per kind of benchmark: name, help, description, its flags, what runs it, fixed defaults
    table = [
        (
            "env",
            "simulator: agent decisions per second per mode (--peer vmas: beside VMAS)",
            "Agent decisions per second of the batch simulator with random actions, per "
            "observation mode, one batch of worlds per process. --peer measures a peer "
            "simulator the same way in the same run and prints the ratio.",
            add_env_bench_args,
            run_env_bench,
            {},
        ),
        (
            "train",
            "PPO end to end: agent steps per second",
            "End-to-end PPO throughput: the real training loop (collection, "
            "updates, run folder, checkpoints) for --seconds, in agent steps per "
            "second, with the experiment's hyperparameters.",
            add_train_bench_args,
            run_train_bench,
            {},
        ),
        (
            "profile",
            "where a training step's time goes, and the machine's limit (= bench train --profile)",
            "Per agent step of real training: the world's step, the observations, "
            "acting, copies, GAE, the update's forward, backward and optimiser; the "
            "multiply-adds of acting and of the update; this core's measured matmul "
            "and layer rates, and the agent steps/s they would allow.",
            add_train_bench_args,
            run_train_bench,
            {"profile": True},
        ),
        (
            "pipeline",
            "for sweeps: two sync trials side by side or one async trial, per two cores (kept for `reproduce`)",
            "Agent steps per second summed over the machine, per two cores: two sync "
            "trials side by side against one async trial, alternating for --rounds; "
            "the faster is kept for this machine, where `ism-lab reproduce` reads it.",
            add_pipeline_bench_args,
            run_pipeline_bench,
            {},
        ),
        (
            "decision",
            "what one decision costs a robot per method: multiply-adds, time, bytes on the radio",
            "Per method: the acting network's multiply-adds and parameters per "
            "robot per decision (the critic is training's), its time on this "
            "machine for a batch of robots, and the bytes each robot sends and "
            "receives per decision.",
            add_decision_bench_args,
            run_decision_bench,
            {},
        ),
        (
            "dashboard",
            "training speed of `ism-lab serve` with a viewer connected, vs headless",
            "Training speed of `ism-lab serve` in windows without and with a viewer "
            "connected (--rounds times, alternating), against headless `ism-lab bench "
            "train` before and after.",
            add_dashboard_bench_args,
            run_dashboard_bench,
            {},
        ),
        (
            "benchmarl",
            "BenchMARL's MAPPO on our worlds beside our PPO: agent steps per second",
            "BenchMARL's MAPPO (through the TorchRL env over BatchEnv) and our own PPO "
            "trainer in one process, per mode, in agent steps per second, end to end. "
            'Needs the optional extra: pip install -e ".[benchmarl]".',
            add_benchmarl_bench_args,
            run_benchmarl_bench,
            {},
        ),
        (
            "render",
            "`ism-lab render`: seconds to play and film N decisions, 1 and 2 floors",
            "Seconds to play and film --decisions decisions as `ism-lab render` does, "
            "with one floor and with two side by side, and the same play without "
            "drawing.",
            add_render_bench_args,
            run_render_bench,
            {},
        ),
        (
            "catalog",
            "the theatre's catalog: milliseconds to list a sweep of N runs",
            "Milliseconds to list a generated sweep output folder of --runs run "
            "folders with the theatre's catalog (the dashboard's Runs tab).",
            add_catalog_bench_args,
            run_catalog_bench,
            {},
        ),
    ]
    for name, help_text, description, add_args, run, defaults in table:
        kind = kinds.add_parser(name, help=help_text, description=description)
        add_args(kind)
        kind.set_defaults(func=run, **defaults)
