"""Shared by the sweep tests: a trial folder as `ism-lab reproduce` leaves it in its
output folder (trained by the trainer itself, to the end or to a stop)."""

from __future__ import annotations

from pathlib import Path

from ism_lab.rl.ppo import train
from ism_lab.rl.runs import RunDir
from ism_lab.sweep.plan import trial_name


def make_trial(sweep, out, layout, mode, seed, stop_at=None) -> RunDir:
    """A trial folder as a sweep leaves it: trained to the end, or interrupted at a
    checkpoint (the trainer's own stop)."""
    cfg = sweep.trial_config(layout, mode, seed)
    run = RunDir(trial_name(layout, mode, seed), Path(out) / "runs")
    run.create(cfg.model_dump(mode="json"))
    train(cfg, run, progress=False, stop_at=stop_at)
    if stop_at is not None:  # keep only the checkpoint a stop leaves, as the mirror does
        for ckpt in run.checkpoints()[:-1]:
            ckpt.unlink()
    return run
