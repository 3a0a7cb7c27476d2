"""Shared by the dashboard tests: a tiny experiment (updates of 512 agent steps, a
small network, short episodes) so real trainer processes produce metrics, weights and
checkpoints in seconds, and a dashboard config pointing at it with runs in a
temporary folder."""

from __future__ import annotations

import fcntl
import os
import termios
from array import array
from pathlib import Path

import pytest
import yaml

from ism_lab.bench.headless_browser import free_port, wait_for  # noqa: F401 - shared by the dashboard tests

TINY_PPO = {
    "buffer_size": 512,
    "batch_size": 256,
    "time_horizon": 32,
    "n_envs": 4,
    "num_epoch": 1,
    "summary_freq": 512,
    "checkpoint_interval": 10_000_000,
    "hidden_units": 32,
    "num_layers": 1,
    "torch_threads": 1,
}


def write_tiny_experiment(folder: Path) -> Path:
    path = Path(folder) / "tiny_experiment.yaml"
    # Short episodes (200 decisions, not 1000) so robot-episodes end, and average
    # rewards appear, within seconds.
    path.write_text(
        yaml.safe_dump(
            {
                "name": "dashboard-test",
                "layout": "open",
                "mode": "shared",
                "seed": 0,
                "world": {"episode_length": 200},
                "ism": {},
                "ppo": TINY_PPO,
            }
        )
    )
    return path


def dashboard_config(folder: Path, **overrides):
    from ism_lab.dashboard.settings import DashboardConfig

    # trainer_nice: a test dashboard's trainer trains on for as long as its module runs,
    # in a session of its own that the kernel weighs as much as the whole test run; on
    # two cores it took a core from the browser and the server the tests wait for
    data = {
        "experiment": str(write_tiny_experiment(folder)),
        "runs_dir": str(Path(folder) / "runs"),
        "weights_every_s": 0.5,
        "target_steps": 10_000_000,
        "trainer_nice": 5,
    }
    data.update(overrides)
    return DashboardConfig(**data)


def running_dashboard(folder: Path):
    """A started dashboard on a free local port whose ISM-Shared trainer has taken its
    first steps; stopped when the generator is closed (a pytest fixture's yield)."""
    from ism_lab.dashboard.server import Dashboard

    d = Dashboard(dashboard_config(folder), host="127.0.0.1", port=free_port())
    d.start()
    try:
        wait_for(lambda: d.trainers.info["shared"].status.get("steps", 0) > 0, what="the ISM-Shared trainer")
        yield d
    finally:
        d.stop()


def settle(d, ticks: int = 1) -> None:
    """Wait until the dashboard's loop has applied everything submitted so far: the
    command queue drained, then `ticks` more loop ticks (so the command it took last has
    also been applied, and the scene redrawn)."""
    wait_for(lambda: d.commands.empty(), what="the command queue to drain")
    start = d.ticks
    wait_for(lambda: d.ticks > start + ticks, what=f"{ticks} more loop tick(s)")


def refused(d, command: str, /, **args) -> str:
    """The message of the UserError that applying `command` (with `args`) raises."""
    from ism_lab.dashboard.commands import Command
    from ism_lab.errors import UserError

    with pytest.raises(UserError) as err:
        d._apply(Command(command, None, args))
    return str(err.value)


def trainers_reported(d) -> None:
    """Wait until every trainer the dashboard runs has reported its status anew (every
    0.5 s, trained or paused): what it was told before has been carried out."""
    before = {mode: (proc, d.trainers.info[mode].status) for mode, proc in d.trainers.procs.items() if proc.alive}
    wait_for(
        lambda: all(
            d.trainers.info[mode].status is not status or not proc.alive for mode, (proc, status) in before.items()
        ),
        what="every trainer's next status",
    )


def pipe_is_full(path) -> bool:
    """Whether the pipe at `path` (/proc/PID/fd/N of either end, or a file descriptor)
    is full: less than a page of it free (Linux fills a pipe page by page, and a write
    that does not fit the last page's rest takes a new one), its writer blocked until
    someone reads."""
    fd = path if isinstance(path, int) else os.open(path, os.O_RDONLY | os.O_NONBLOCK)
    try:
        waiting = array("i", [0])
        fcntl.ioctl(fd, termios.FIONREAD, waiting)
        return waiting[0] > fcntl.fcntl(fd, fcntl.F_GETPIPE_SZ) - os.sysconf("SC_PAGE_SIZE")
    finally:
        if fd is not path:
            os.close(fd)


def full_pipes_between(reader: int, writer: int) -> list[str]:
    """The pipes process `writer` shares with process `reader` that are full."""

    def pipes(pid: int) -> dict[str, str]:
        out = {}
        for fd in os.listdir(f"/proc/{pid}/fd"):
            try:
                target = os.readlink(f"/proc/{pid}/fd/{fd}")
            except OSError:
                continue
            if target.startswith("pipe:"):
                out[target] = f"/proc/{pid}/fd/{fd}"
        return out

    theirs = pipes(writer)
    return [target for target, path in pipes(reader).items() if target in theirs and pipe_is_full(path)]
