"""Real folders for the theatre's tests, made once per test session, for every xdist worker
(conftest.py imports these fixtures; `made_once`):

* `theatre_sweep`: a sweep output folder of one layout (open), two modes (local, shared),
  one seed, with its baselines, made by `ism-lab reproduce --quick --cpus 1` (the sweep's
  own command; one CPU runs its tasks in this process, without Ray's start-up).
  `test_reproduce_on_ray.py` checks that the same command on Ray makes the same folder.
* `theatre_run`: a run folder from a tiny `ism-lab train` (global mode).

Both with episodes of 50 decisions, so that a few thousand steps end episodes and the
arena's tests finish several in a second or two. Tests must treat them as read-only
(they are watched folders); `copy_tree` gives a test its own copy to break.
"""

from __future__ import annotations

import hashlib
import shutil
from pathlib import Path

import pytest

from tests.made_once import made_once

EPISODE = 50
# `ism-lab reproduce` arguments of the theatre's sweep (without --cpus and --out)
SWEEP_ARGV = [
    "--quick",
    "--layouts",
    "open",
    "--modes",
    "local",
    "shared",
    "--seeds",
    "1",
    "--steps",
    "1024",
    "--eval-steps",
    "100",
    "--set",
    f"world.episode_length={EPISODE}",
]
TRAIN_SET = {
    "world.n_robots": 3,
    "world.episode_length": EPISODE,
    "ppo.n_envs": 4,
    "ppo.time_horizon": 32,
    "ppo.batch_size": 128,
    "ppo.summary_freq": 384,
    "ppo.checkpoint_interval": 768,
    "ppo.torch_threads": 1,
}


def make_sweep_folder(out: Path) -> Path:
    import contextlib
    import io

    from ism_lab.cli import main

    with contextlib.redirect_stdout(io.StringIO()) as log:
        rc = main(["reproduce", *SWEEP_ARGV, "--cpus", "1", "--out", str(out)])
    assert rc == 0, log.getvalue()[-3000:]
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
        out[p.relative_to(folder).as_posix()] = (
            p.is_dir(),
            st.st_size,
            st.st_mtime_ns,
            None if p.is_dir() else hashlib.sha256(p.read_bytes()).hexdigest(),
        )
    return out


def copy_tree(src: Path, dst: Path) -> Path:
    shutil.copytree(src, dst)
    return dst


@pytest.fixture(scope="session")
def theatre_sweep(tmp_path_factory) -> Path:
    return made_once(tmp_path_factory, "theatre/sweep", make_sweep_folder)


@pytest.fixture(scope="session")
def theatre_run(tmp_path_factory) -> Path:
    return made_once(tmp_path_factory, "theatre/global_run", make_run_folder)
