"""`ism-lab train`: headless PPO training into a run folder under runs/.

    ism-lab train --config static_configs/experiments/default.yaml --layout office \\
        --mode shared --robots 4 --steps 2500000 --seed 0 --run-dir runs/office_shared
    ism-lab train --run-dir runs/office_shared --resume        # continue after a stop
"""

from __future__ import annotations

import argparse
import math
from pathlib import Path

from ism_lab.errors import UserError
from ism_lab.experiment_flags import OVERRIDES, add_experiment_args, add_logger_arg, experiment_overrides
from ism_lab.interventions.schedule import SCHEDULE_FILE, load_schedule

DESCRIPTION = """\
Train one PPO policy shared by a team of robots, headless. The run folder gets the
resolved config, metrics (CSV, JSON lines, TensorBoard or the trackers of --logger),
checkpoints and the final policy. Ctrl+C stops with a checkpoint; --resume continues from the last one."""
EXAMPLES = """\
examples:
  ism-lab train --layout office --mode shared --robots 4 --steps 2500000 --run-dir runs/office_shared
  ism-lab train --run-dir runs/office_shared --resume              # continue after a stop
  ism-lab train --run-dir /scratch/exp1 --set ppo.encoder=cnn      # any folder, any config key
  ism-lab train --logger tensorboard wandb --run-dir runs/a        # W&B too (offline; wandb sync)
  ism-lab train --schedule changes.yaml --run-dir runs/b           # changes at given steps (docs/COMMAND_LINE.md)"""
# what a resumed run may change: its length, where it runs and where it logs, nothing that
# alters the problem
RESUME_MAY_CHANGE = {"steps", "device", "logger"}


def register(sub) -> None:
    p = sub.add_parser(
        "train",
        help="train a team policy with PPO, headless, into a run folder",
        description=DESCRIPTION,
        epilog=EXAMPLES,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    add_experiment_args(p)
    add_logger_arg(p)
    p.add_argument(
        "--run-dir",
        metavar="DIR",
        help="run folder: any path (/scratch/exp1, ../runs/a) or a bare name, which goes under runs/ "
        "(default: runs/<name>_<layout>_<mode>_<N>r_seed<S> from the config)",
    )
    p.add_argument(
        "--resume",
        action="store_true",
        help="continue the run in --run-dir from its last checkpoint (only --steps, --device and --logger may change)",
    )
    p.add_argument(
        "--schedule",
        metavar="FILE",
        help="a schedule (YAML): changes of team, layout, network, occlusion and the worlds' items "
        "at given steps, each landing before the next rollout (a resumed run keeps its own)",
    )
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(func=run_train)


def load_config(args):
    from ism_lab.config import load_experiment

    return load_experiment(args.config, overrides=experiment_overrides(args))


def default_run_name(cfg) -> str:
    layout = Path(cfg.layout).stem
    return f"{cfg.name}_{layout}_{cfg.mode}_{cfg.world.n_robots}r_seed{cfg.seed}"


def resume_config(run, args):
    """The run's own config; only --steps, --device and --logger may differ from it."""
    from ism_lab.config import ExperimentConfig, apply_overrides, validate_section
    from ism_lab.rl.loggers import flatten

    data = run.read_config()
    saved = validate_section(ExperimentConfig, data, str(run.config_path))
    changes = {k: v for k, v in experiment_overrides(args).items()}
    may_change = {OVERRIDES[f] for f in RESUME_MAY_CHANGE}
    # Repeating the run's own values is fine (rerunning the same command with --resume);
    # only a value that differs from the saved config is refused.
    saved_flat = flatten(saved.model_dump(mode="json"))
    refused = []
    for key, value in changes.items():
        if key in may_change:
            continue
        flag = next((f"--{f}" for f, k in OVERRIDES.items() if k == key), f"--set {key}")
        if key not in saved_flat:
            refused.append(f"{flag} (no such key)")
        elif saved_flat[key] != value:
            refused.append(f"{flag} {value} (the run has {saved_flat[key]})")
    if args.config:  # the same config file again is fine; one that differs is not
        given = flatten(load_config(args).model_dump(mode="json"))
        refused += [
            f"--config {args.config}: {k} {given[k]} (the run has {v})"
            for k, v in saved_flat.items()
            if k not in may_change and given.get(k) != v and k not in changes
        ]
    if refused:
        what = refused
        raise UserError(
            f"cannot change {', '.join(what)} when resuming {run.path}; a resumed run keeps its "
            "config (only --steps, --device and --logger may change); start a new --run-dir instead"
        )
    allowed = {OVERRIDES[f]: changes[OVERRIDES[f]] for f in RESUME_MAY_CHANGE if OVERRIDES[f] in changes}
    return validate_section(ExperimentConfig, apply_overrides(data, allowed), str(run.config_path))


def resume_schedule(run, args):
    """The schedule the run started with (its folder's copy); a --schedule on resume must
    be the same one."""
    kept = run.path / SCHEDULE_FILE
    schedule = load_schedule(kept) if kept.is_file() else None
    if args.schedule:
        given = load_schedule(args.schedule)
        if schedule is None or given.to_yaml() != schedule.to_yaml():
            had = f"its own {kept}" if schedule is not None else "no schedule"
            raise UserError(
                f"--schedule {args.schedule}: a resumed run keeps the schedule it started with ({had}); "
                "start a new --run-dir to train with another"
            )
    return schedule


def run_train(args) -> int:
    from ism_lab.rl.ppo import train
    from ism_lab.rl.loggers import check_loggers
    from ism_lab.rl.trainer import check_trainable, resolve_device
    from ism_lab.rl.runs import RunDir

    if args.resume:
        if not args.run_dir:
            raise UserError("--resume needs --run-dir DIR (the run folder to continue)")
        run = RunDir.from_cli(args.run_dir)
        if not run.path.is_dir():
            raise UserError(f"no run at {run.path} to resume")
        cfg = resume_config(run, args)
        schedule = resume_schedule(run, args)
        check_loggers(cfg.log.loggers)
        run.load_last_checkpoint()  # refuse a missing or corrupt checkpoint before anything else
        result = train(
            cfg,
            run,
            resume=True,
            progress=not args.quiet,
            config_to_write=cfg.model_dump(mode="json"),
            schedule=schedule,
        )
    else:
        cfg = load_config(args)
        run = RunDir.from_cli(args.run_dir) if args.run_dir else RunDir(default_run_name(cfg))
        resolve_device(cfg.ppo.device)  # refuse --device cuda without CUDA before making the folder
        check_trainable(cfg)  # and a method that could not learn here (CommNet, no message arrives)
        check_loggers(cfg.log.loggers)  # and a tracker that is not installed
        schedule = None
        if args.schedule:
            schedule = load_schedule(args.schedule)
            schedule.check(cfg)  # and a bad schedule, naming its line
        run.create(cfg.model_dump(mode="json"))
        if schedule is not None:
            run.keep_schedule(schedule)  # the run keeps what it ran (and its resume runs it)
        result = train(cfg, run, progress=not args.quiet, schedule=schedule)
    reward = result.get("final_avg_reward")
    shown = f"{reward:.2f}" if isinstance(reward, float) and math.isfinite(reward) else "n/a (no episode ended yet)"
    print(
        f"{result['status']}: {result['steps']} steps in {result['wall_time']:.0f} s "
        f"({result['steps_per_s'] or 0:.0f} steps/s), final average reward {shown}; run folder {run.path}"
    )
    return 0
