import os
import shutil
import signal
import tempfile
from pathlib import Path

import numpy as np
import pytest

from ism_lab.config import ISMConfig, WorldConfig
from ism_lab.env import BatchEnv

_REAL_HOME = os.environ.get("HOME")


def pytest_configure(config):
    """The whole run (each xdist worker too) has a fresh, empty HOME of its own, as on a
    machine that never ran the lab or Ray: no test reads what the user's home holds (a
    Ray token a local Ray start left in ~/.ray, a cache) or writes into it. Tests that
    care what HOME holds (tests/test_ray_address.py) make one of their own."""
    config._ism_lab_home = tempfile.mkdtemp(prefix="ism-lab-test-home-")
    os.environ["HOME"] = config._ism_lab_home


def pytest_unconfigure(config):
    home = getattr(config, "_ism_lab_home", None)
    if home:
        if _REAL_HOME is None:
            os.environ.pop("HOME", None)
        else:
            os.environ["HOME"] = _REAL_HOME
        shutil.rmtree(home, ignore_errors=True)


NONE = np.array([0, 0, 0, 0])
FORWARD = np.array([1, 0, 0, 0])
FIRE = np.array([0, 0, 0, 1])


def staged_env(robots, packages=(), trash=(), layout="open", mode="shared", **world):
    """One world with robots at given (x, y, heading) and exactly the given items."""
    cfg = WorldConfig(n_robots=len(robots), n_packages=0, n_trash=0, **world)
    env = BatchEnv(cfg, ISMConfig(), layout=layout, mode=mode, n_envs=1, n_robots=len(robots), seed=0)
    for i, (x, y, h) in enumerate(robots):
        env.place_robot(0, i, (x, y), h)
    for p in packages:
        env.place_item(0, "package", p)
    for t in trash:
        env.place_item(0, "trash", t)
    return env


def act(env, *per_robot):
    """Actions for world 0, one 4-vector per robot."""
    return np.array(per_robot, dtype=np.int64).reshape(1, env.n_robots, 4)


@pytest.fixture
def stage():
    return staged_env


@pytest.fixture(autouse=True)
def python_default_ctrl_c():
    """Every test starts with Python's own SIGINT handler, as `ism-lab` started from a
    terminal has it. A library used by an earlier test in this process (Ray's driver,
    a server) may leave another handler, or SIGINT ignored, which the subprocesses a
    test starts would inherit (an ignored SIGINT survives exec): a Ctrl+C test then
    waits for a process that cannot hear it."""
    if signal.getsignal(signal.SIGINT) is not signal.default_int_handler:
        signal.signal(signal.SIGINT, signal.default_int_handler)
    yield


@pytest.fixture(scope="session", autouse=True)
def no_machine_measurements(tmp_path_factory):
    """`ism-lab bench pipeline` keeps its measurement per user and machine, and `reproduce`
    chooses a sweep's pipeline from it: the tests read an empty cache of their own, so a
    measurement on the developer's machine changes no test (tests/test_pipeline_choice.py)."""
    import os

    old = os.environ.get("ISM_LAB_CACHE_DIR")
    os.environ["ISM_LAB_CACHE_DIR"] = str(tmp_path_factory.mktemp("ism-lab-cache"))
    yield
    if old is None:
        os.environ.pop("ISM_LAB_CACHE_DIR", None)
    else:
        os.environ["ISM_LAB_CACHE_DIR"] = old


@pytest.fixture(scope="session")
def quick_trial(tmp_path_factory):
    """A trial of the --quick sweep (static_configs/experiments/paper_quick.yaml) as a
    sweep leaves it, trained once per session (`made_once`) and copied into OUT/runs/ for
    each test that asks (tests change their copies): quick_trial(out, "open", "local", 0,
    stop_at=2048) -> its RunDir there. Several sweep tests start from the same trials."""
    from ism_lab.rl.runs import RunDir
    from ism_lab.sweep.config import load_sweep
    from ism_lab.sweep.plan import trial_name
    from tests.sweep_helpers import make_trial
    from tests.made_once import made_once

    def copy(out, layout, mode, seed, stop_at=None):
        store = made_once(
            tmp_path_factory,
            f"quick_trial_{layout}_{mode}_{seed}_{stop_at}",
            lambda f: make_trial(load_sweep(quick=True), f, layout, mode, seed, stop_at=stop_at),
        )
        name = trial_name(layout, mode, seed)
        folder = Path(out) / "runs" / name
        shutil.copytree(store / "runs" / name, folder)
        return RunDir(folder.name, folder.parent)

    return copy


# the theatre's real sweep and run folders, made once per session (tests/theatre_fixtures.py)
from theatre_fixtures import theatre_run, theatre_sweep  # noqa: E402, F401
