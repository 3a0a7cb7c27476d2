"""`train`: the loop of `ism-lab train` and of every sweep trial, CleanRL-style: read it
from top to bottom.

    trainer = Trainer(cfg, run)            worlds, network, optimiser, counters (trainer.py)
    while steps < max_steps:
        batch = trainer.collect()          1. anneal learning rate, clip range and entropy coefficient
                                           2. a batch of time_horizon steps from n_envs x n_robots
                                              robots (pipeline.py; async: the one collected during
                                              the last update, the next one started now)
        trainer.learn(batch)               3. GAE advantages and returns            (update.py)
                                           4. num_epoch passes of the clipped objective (update.py)
                                           5. metrics row per summary window, checkpoint every
                                              checkpoint_interval
    trainer.close(status)                  partial window, checkpoint, policy.pt, summary.json

What is left here is what a terminal adds: the progress bar, a Ctrl+C or SIGTERM that is
never lost (it rewinds to the last whole update and saves that; async: the buffer in
flight is dropped, and `--resume` collects it again), and the early stops a sweep or a
benchmark asks for. The dashboard drives the same Trainer from its own loop.
"""

from __future__ import annotations

import math
import time

from ism_lab.rl.ctrl_c import CtrlC
from ism_lab.rl.trainer import Trainer, set_threads


def train(
    cfg,
    run,
    *,
    resume: bool = False,
    device: str | None = None,
    progress: bool = True,
    stop_at: int | None = None,
    time_limit: float | None = None,
    config_to_write: dict | None = None,
    schedule=None,
) -> dict:
    """Train (or resume) the run in `run` (a `ism_lab.rl.runs.RunDir` whose config.yaml is
    already written). `cfg` is the ExperimentConfig.

    stop_at / time_limit: end early, at the first update boundary past that many agent
    steps / seconds, with a checkpoint (status "stopped"; `--resume` continues it).
    config_to_write: written to the run's config.yaml once every check has passed (a
    resume that extends --steps), so a refused resume changes nothing.
    schedule: an `ism_lab.interventions.schedule.Schedule`, its changes made at their steps.
    Returns the summary dict that is also written to summary.json."""
    from tqdm import tqdm

    set_threads(cfg.ppo.torch_threads, sides=2 if cfg.ppo.pipeline == "async" else 1)
    # a checkpoint first (on resume), so a bad run fails before anything is built or written
    checkpoint = run.load_last_checkpoint() if resume else None
    trainer = Trainer(
        cfg, run, device=device, checkpoint=checkpoint, config_to_write=config_to_write, schedule=schedule
    )
    max_steps = cfg.ppo.max_steps
    bar = tqdm(
        total=max_steps,
        initial=min(trainer.counters.steps, max_steps),
        unit="step",
        unit_scale=True,
        dynamic_ncols=True,
        disable=not progress,
        desc=run.name,
    )

    status = "stopped"
    t_begin = time.perf_counter()
    ctrl_c = CtrlC().install()  # a Ctrl+C or SIGTERM is raised at the checks, before and after each rollout
    try:
        while (
            not trainer.completed
            and (stop_at is None or trainer.counters.steps < stop_at)
            and (time_limit is None or time.perf_counter() - t_begin < time_limit)
        ):
            ctrl_c.check()
            batch = trainer.collect()
            ctrl_c.check()
            row = trainer.learn(batch)
            bar.update(trainer.batch_steps)
            if trainer.skipped:
                bar.write(f"warning: {trainer.skipped}")
            if row is not None and math.isfinite(row["avg_reward"]):  # an episode ended in the window
                bar.set_postfix(avg_reward=f"{row['avg_reward']:.1f}", refresh=False)
    except KeyboardInterrupt:
        status = "interrupted"
        trainer.rewind()
        how = f"interrupted ({ctrl_c.signal_name or 'SIGINT'})"
        run.log(f"{how}; saving a checkpoint at {trainer.counters.steps} steps")
        bar.write(f"{how}: saving a checkpoint at {trainer.counters.steps} steps in {run.path}")
    except BaseException as exc:
        trainer.fail(exc)  # the last periodic checkpoint stays the resume point
        raise
    finally:
        ctrl_c.uninstall()
        bar.close()

    result = trainer.close(status)  # "completed" once max_steps is reached
    if status == "interrupted":
        raise KeyboardInterrupt
    return result
