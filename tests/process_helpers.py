"""Is a process still there? For the tests that no process outlives its parent."""

from __future__ import annotations

import re
import time
from pathlib import Path


def alive(pid: int) -> bool:
    """True while `pid` runs (or sleeps, or is stopped). A zombie counts as gone: it holds
    no memory or CPU, and reaping an orphan is the init process's job, not ours."""
    try:
        stat = Path(f"/proc/{pid}/stat").read_text()
    except (FileNotFoundError, ProcessLookupError):
        return False
    return stat[stat.rindex(")") + 2] not in "ZX"


def wait_gone(pid: int, timeout: float = 10.0) -> bool:
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        if not alive(pid):
            return True
        time.sleep(0.05)
    return not alive(pid)


def collector_pids(run: Path) -> list[int]:
    """The async collector processes a run folder's train.log names, oldest first."""
    log = Path(run) / "train.log"
    text = log.read_text() if log.is_file() else ""
    return [int(p) for p in re.findall(r"async pipeline: collector process (\d+)", text)]
