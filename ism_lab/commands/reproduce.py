"""`ism-lab reproduce`: the paper's Tables I and II as a sweep on Ray, then REPORT.md.

    ism-lab reproduce                                   # static_configs/experiments/paper.yaml
    ism-lab reproduce --seeds 3 --layouts open          # a part; rerun with more to add the rest
    ism-lab reproduce --ray-address 10.0.0.5:6379       # the same sweep on an existing cluster
    ism-lab reproduce --quick                           # the whole pipeline in a few minutes
    ism-lab reproduce --set ppo.encoder=cnn --out runs/reproduce/paper_cnn   # a variant
    ism-lab reproduce --config static_configs/experiments/baselines.yaml --plan   # what it would run

The output folder (--out, default runs/reproduce/<config name>) is the sweep's state: run
the same command again after a stop and finished trials are kept, interrupted ones
resume from their last checkpoint.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from ism_lab.errors import UserError
from ism_lab.experiment_flags import add_logger_arg, logger_names
from ism_lab.methods import MODE_CHOICES


def register(sub) -> None:
    p = sub.add_parser(
        "reproduce",
        help="the paper's sweep (layouts x modes x seeds) on Ray, then REPORT.md",
        description="The paper's Tables I and II as a sweep on Ray (one trial per layout, mode\n"
        "and seed, each evaluated with every team size), then REPORT.md.",
        epilog="examples:\n" + "\n".join(__doc__.split("\n")[2:]),
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("--config", metavar="YAML", help="sweep config (default: static_configs/experiments/paper.yaml)")
    p.add_argument(
        "--quick", action="store_true", help="tiny budget end to end (static_configs/experiments/paper_quick.yaml)"
    )
    p.add_argument("--seeds", type=int, metavar="K", help="seeds per layout and mode (seeds 0 .. K-1)")
    p.add_argument(
        "--steps", type=int, metavar="N", help="agent steps per trial: robot decisions, summed over the team"
    )
    p.add_argument("--eval-steps", type=int, metavar="N", help="team decision steps per team size when evaluating")
    p.add_argument("--layouts", nargs="+", metavar="LAYOUT", help="layout names or files")
    p.add_argument(
        "--schedule",
        metavar="FILE",
        help="a schedule every trial trains with (docs/COMMAND_LINE.md), or 'none', in place of the "
        "sweep file's `schedule:`; a sweep with and one without, same seeds, compare with `ism-lab compare`",
    )
    p.add_argument("--modes", nargs="+", metavar="MODE", help=f"{MODE_CHOICES}")
    p.add_argument(
        "--set",
        action="append",
        metavar="KEY=VALUE",
        dest="set_items",
        help="an experiment key for every trial, e.g. --set ppo.encoder=cnn (repeatable)",
    )
    add_logger_arg(p)
    p.add_argument(
        "--ray-address",
        metavar="ADDR",
        help="an existing Ray cluster (HOST:PORT as `ray start --head` prints it, ray://HOST:PORT or "
        "auto); its token is read as Ray reads it (RAY_AUTH_TOKEN_PATH, RAY_AUTH_TOKEN or "
        "~/.ray/auth_token); default: a local Ray",
    )
    p.add_argument(
        "--cpus",
        type=int,
        metavar="N",
        help="CPUs of the local Ray (default: all cores); 1 runs the tasks one after another "
        "in this process, without Ray. Where the sweep does not set ppo.pipeline, the trials "
        "take the faster on these CPUs (ism_lab/sweep/pipeline_choice.py): an async trial uses two",
    )
    p.add_argument("--out", metavar="DIR", help="output folder, any path (default: runs/reproduce/<config name>)")
    p.add_argument(
        "--reuse",
        metavar="DIR",
        help="another sweep's output folder: trials it trained with the same config are copied, "
        "not trained again (e.g. evaluate the paper sweep's policies under new conditions)",
    )
    p.add_argument(
        "--report-only",
        action="store_true",
        help="only rebuild REPORT.md from what the output folder holds (also while a sweep runs; a "
        "folder with tables/ but no sweep.json, as under docs/results/, is rebuilt from its tables)",
    )
    p.add_argument(
        "--plan",
        action="store_true",
        help="only check the sweep and say what it would run (trials, evaluations, what --reuse would "
        "take); writes nothing and starts no Ray",
    )
    p.set_defaults(func=run_reproduce)


def run_reproduce(args) -> int:
    from ism_lab.report.write import write_report
    from ism_lab.sweep.driver import run_sweep
    from ism_lab.sweep.config import load_sweep

    if args.cpus is not None and args.cpus < 1:
        raise UserError(f"--cpus must be at least 1 (got {args.cpus})")
    if args.cpus is not None and args.ray_address:
        raise UserError("--cpus sizes the local Ray; a cluster given by --ray-address has its own CPUs")
    if args.ray_address:
        from ism_lab.sweep.cluster import check_address

        # before anything is written, and before the layouts are checked (seconds)
        check_address(args.ray_address)
    from ism_lab.config import parse_set_option

    overrides = parse_set_option(args.set_items)
    loggers = logger_names(args.logger)
    if loggers is not None:  # every trial its own tracked run, grouped by the sweep's name (rl/loggers.py)
        overrides["log.loggers"] = loggers
    sweep = load_sweep(
        args.config,
        quick=args.quick,
        seeds=args.seeds,
        steps=args.steps,
        layouts=args.layouts,
        modes=args.modes,
        eval_steps=args.eval_steps,
        overrides=overrides,
        schedule=args.schedule,
    )
    out = Path(args.out) if args.out else Path("runs") / "reproduce" / sweep.config.name
    if args.report_only:
        from ism_lab.report.from_tables import can_rerender, rerender

        # a committed report (docs/results/*): no run folders, only its tables
        print(f"report: {rerender(out) if can_rerender(out) else write_report(out)}")
        return 0
    pipeline, why = sweep_pipeline(sweep, out, args.cpus, args.ray_address)
    sweep.config.overrides = {**sweep.config.overrides, "ppo.pipeline": pipeline}
    print(f"pipeline {pipeline}: {why}")
    if args.reuse and not (Path(args.reuse) / "runs").is_dir():
        raise UserError(f"--reuse {args.reuse}: no sweep output folder there (no runs/ folder)")
    if args.plan:
        print(describe_plan(sweep, out, Path(args.reuse) if args.reuse else None))
        return 0
    result = run_sweep(
        sweep, out, address=args.ray_address, cpus=args.cpus, reuse=Path(args.reuse) if args.reuse else None
    )
    report = write_report(out)
    print(f"report: {report}")
    if result.failed:
        print(
            f"{len(result.failed)} task(s) failed: {', '.join(result.failed)}; the report leaves them out; "
            "see error.txt in their folders, then run the same command again"
        )
        return 1
    return 0


def sweep_pipeline(sweep, out: Path, cpus: int | None, address: str | None) -> tuple[str, str]:
    """The trials' ppo.pipeline and why: what the sweep says (its file, --set, the base
    experiment, or the trials already in `out`), else the faster here."""
    from ism_lab.config import read_yaml
    from ism_lab.rl.runs import RunDir
    from ism_lab.sweep.pipeline_choice import choose_pipeline
    from ism_lab.sweep.plan import tasks_of

    explicit = sweep.config.overrides.get("ppo.pipeline") or (read_yaml(sweep.experiment_path).get("ppo") or {}).get(
        "pipeline"
    )
    trials = [t for t in tasks_of(sweep, out) if t.kind == "trial"]
    todo = 0
    for t in trials:
        run = RunDir(t.folder.name, t.folder.parent)
        if not run.exists():
            todo += 1
            continue
        if explicit is None:  # a sweep never mixes the two: go on as it began
            explicit = (run.read_config().get("ppo") or {}).get("pipeline", "sync")
        todo += run.read_summary().get("status") != "completed"
    return choose_pipeline(explicit=explicit, cpus=cpus, address=address, trials_to_train=todo)


def describe_plan(sweep, out: Path, reuse: Path | None) -> str:
    """What `reproduce` would do with this sweep and output folder, as text."""
    from ism_lab.sweep.conditions import expand
    from ism_lab.sweep.plan import plan, reusable_trials, tasks_of

    c = sweep.config
    tasks = plan(sweep, out)
    taken = {t.name: other for t, other in reusable_trials(tasks_of(sweep, out), reuse)} if reuse else {}
    trials = [t for t in tasks if t.kind == "trial"]
    steps = trials[0].config.ppo.max_steps if trials else 0
    lines = [
        f"sweep {c.name} ({sweep.source}): layouts {', '.join(c.layouts)}; modes {', '.join(c.modes)}; "
        f"seeds {', '.join(map(str, sweep.seeds))}; {steps:,} agent steps per trial; evaluated with "
        f"{', '.join(map(str, c.eval.robots))} robots, {c.eval.steps:,} team decision steps each",
        f"{len(expand(c.conditions))} evaluation condition(s)"
        + (
            ": " + "; ".join(f"{len(expand([g]))} for {', '.join(g.modes or c.modes)}" for g in c.conditions)
            if c.conditions
            else ""
        ),
        f"into {out}:",
    ]
    for t in tasks:
        what = f"take from {taken[t.name]}, evaluate only" if t.name in taken and t.action == "fresh" else t.action
        lines.append(f"  {t.kind:<8} {t.name:<36} {what}")
    todo = [t for t in trials if t.action in ("fresh", "resume") and t.name not in taken]
    lines.append(
        f"{len(trials)} trial(s): {len(todo)} to train ({sum(steps - t.steps_done for t in todo):,} agent "
        f"steps), {len(taken)} taken from --reuse; {len(tasks) - len(trials)} baseline evaluation(s)"
    )
    return "\n".join(lines)
