"""Real folders for the theatre's tests, made once per test session (conftest.py imports
these fixtures):

* `theatre_sweep`: a sweep output folder of one layout (open), two modes (local, shared),
  one seed, with its baselines, made by the sweep's own code (plan, the tasks' bodies,
  the driver's mirroring of their files), task by task in this process. `ism-lab
  reproduce --quick` makes the same folder on Ray, whose start alone takes half a minute
  on a 2-core machine; `test_theatre_catalog.py` checks one such folder too (slow).
* `theatre_run`: a run folder from a tiny `ism-lab train` (global mode).

Both with episodes of 50 decisions, so that a few thousand steps end episodes and the
arena's tests finish several in a second or two. Tests must treat them as read-only
(they are watched folders); `copy_tree` gives a test its own copy to break.
"""

from __future__ import annotations

import hashlib
import json
import shutil
from pathlib import Path

import pytest

EPISODE = 50
SWEEP_ARGS = dict(quick=True, layouts=["open"], modes=["local", "shared"], seeds=1, steps=1024, eval_steps=100,
                  overrides={"world.episode_length": EPISODE})
TRAIN_SET = {"world.n_robots": 3, "world.episode_length": EPISODE, "ppo.n_envs": 4, "ppo.time_horizon": 32,
             "ppo.batch_size": 128, "ppo.summary_freq": 384, "ppo.checkpoint_interval": 768,
             "ppo.torch_threads": 1}


def make_sweep_folder(out: Path) -> Path:
    from ism_lab.sweep.config import load_sweep
    from ism_lab.sweep.driver import TASK_FILE, record_invocation
    from ism_lab.sweep.plan import payload, plan
    from ism_lab.sweep.trial import run_task, write_files

    sweep = load_sweep(**SWEEP_ARGS)
    record_invocation(out, sweep, {"argv": ["tests/theatre_fixtures.py"], "planned": {}})
    for task in plan(sweep, out):
        for event in run_task(payload(task, 1)):
            if event["event"] in ("files", "finished"):
                write_files(task.folder, event["files"])   # as the driver mirrors a task's files
        (task.folder / TASK_FILE).write_text(json.dumps({"host": "test", "action": task.action}) + "\n")
    return out


def make_run_folder(path: Path) -> Path:
    from ism_lab.cli import main

    args = ["train", "--run-dir", str(path), "--mode", "global", "--steps", "1536", "--seed", "3", "--quiet"]
    for k, v in TRAIN_SET.items():
        args += ["--set", f"{k}={v}"]
    assert main(args) == 0
    return path


def fingerprint(folder: Path) -> dict:
    """Every file under `folder` (hidden ones too): size, modification time and digest."""
    out = {}
    for p in sorted(Path(folder).rglob("*")):
        st = p.lstat()
        out[p.relative_to(folder).as_posix()] = (p.is_dir(), st.st_size, st.st_mtime_ns,
                                                  None if p.is_dir() else hashlib.sha256(p.read_bytes()).hexdigest())
    return out


def copy_tree(src: Path, dst: Path) -> Path:
    shutil.copytree(src, dst)
    return dst


@pytest.fixture(scope="session")
def theatre_sweep(tmp_path_factory) -> Path:
    return make_sweep_folder(tmp_path_factory.mktemp("theatre") / "sweep")


@pytest.fixture(scope="session")
def theatre_run(tmp_path_factory) -> Path:
    return make_run_folder(tmp_path_factory.mktemp("theatre") / "global_run")
