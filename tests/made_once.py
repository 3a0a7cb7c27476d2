"""A folder that tests read, made once per test session, also when pytest-xdist splits
the session over worker processes (pyproject.toml: two workers)."""

from __future__ import annotations

import os
import shutil
from pathlib import Path

from filelock import FileLock


def made_once(tmp_path_factory, name: str, make) -> Path:
    """The folder `make(folder)` makes, made once per test session, also when
    pytest-xdist splits the session over worker processes: the first worker to ask makes
    it (under a file lock beside it), the others wait and take it as it is."""
    base = tmp_path_factory.getbasetemp()
    if os.environ.get("PYTEST_XDIST_WORKER"):
        base = base.parent  # the folder all workers' temporary folders are in
    folder = base / name  # `name` may hold folders: "theatre/sweep" is a folder named sweep
    key = name.replace("/", "_")
    done = base / f"{key}.done"
    with FileLock(str(base / f"{key}.lock")):
        if not done.exists():
            shutil.rmtree(folder, ignore_errors=True)
            folder.parent.mkdir(parents=True, exist_ok=True)
            make(folder)
            done.touch()
    return folder
