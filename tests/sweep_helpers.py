"""Shared by the sweep tests: a trial folder as `ism-lab reproduce` leaves it in its
output folder (trained by the trainer itself, to the end or to a stop), the quick
trials' evaluation budget, and reading a table."""

from __future__ import annotations

import csv
from pathlib import Path

from ism_lab.rl.ppo import train
from ism_lab.rl.runs import RunDir
from ism_lab.sweep.plan import trial_name

# The trials' evaluation: 100 team decision steps per team size, not the quick config's
# 400 (the numbers mean nothing here; each is checked against the files it came from).
# Half of a quick task's time was its evaluation.
EVAL_STEPS = ["--eval-steps", "100"]


REPO = Path(__file__).resolve().parent.parent
QUICK = REPO / "static_configs" / "experiments" / "paper_quick.yaml"


def tiny_sweep_text(name: str) -> str:
    """The quick sweep's file renamed `name`, its experiment an absolute path (so the file
    may live anywhere), evaluated with the training team of 4 for one episode of 100
    decisions (Table II's own rows, and the declared endpoint's count, follow)."""
    text = (
        QUICK.read_text()
        .replace("name: paper_quick", f"name: {name}")
        .replace("experiment: default.yaml", f"experiment: {REPO / 'static_configs/experiments/default.yaml'}")
        .replace("robots: [3, 4, 5]", "robots: [4]")
        .replace("  steps: 400 ", "  steps: 100 ")
        .replace("  episodes: 4\n", "  episodes: 1\n")
    )
    assert "robots: [4]" in text and "  steps: 100 " in text and "  episodes: 1\n" in text
    return text


def read_csv(path) -> list[dict]:
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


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
