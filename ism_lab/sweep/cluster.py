"""Where a sweep runs: a local Ray on this machine's cores, or an existing Ray cluster
(`--ray-address`), and a description of the machine for the report.

On a cluster the workers get this repository as Ray's working_dir (code and layouts,
without .venv, runs or checkpoints), so they need only the same Python packages
installed, not a copy of the project or a shared filesystem.
"""

from __future__ import annotations

import logging
import os
import platform
import re
import socket
import subprocess
import sys
from pathlib import Path

from ism_lab.config import REPO_ROOT
from ism_lab.errors import UserError

_ADDRESS_RE = re.compile(r"^(ray://)?(?P<host>[A-Za-z0-9_.\-]+|\[[0-9A-Fa-f:]+\]):(?P<port>\d{1,5})$")
PROBE_TIMEOUT_S = 5.0
# what a cluster's workers do not need from the repository (Ray itself leaves out .git
# and .venv, and files that .gitignore names)
WORKING_DIR_EXCLUDES = ["runs", "**/__pycache__", ".pytest_cache", ".hypothesis", ".benchmarks", "*.pt",
                        "*.onnx", "*.egg-info"]


def check_address(address: str) -> None:
    """A Ray address is `auto`, HOST:PORT (the head's GCS, usually port 6379) or
    ray://HOST:PORT (Ray Client, usually 10001). A TCP probe first, because ray.init
    keeps retrying an unreachable address for minutes before it gives up."""
    if address == "auto":
        return
    m = _ADDRESS_RE.match(address)
    if not m or not 0 < int(m["port"]) < 65536:
        raise UserError(f"bad --ray-address {address!r}: use HOST:PORT (a Ray head, e.g. 10.0.0.5:6379), "
                        "ray://HOST:PORT (Ray Client) or auto (a cluster started on this machine)")
    host = m["host"].strip("[]")
    try:
        with socket.create_connection((host, int(m["port"])), timeout=PROBE_TIMEOUT_S):
            pass
    except OSError as exc:
        raise UserError(f"cannot reach a Ray cluster at {address} ({exc.strerror or exc}); is `ray start --head` "
                        "running there, and is the port open from this machine?") from None


def connect(address: str | None, cpus: int | None, out: Path) -> dict:
    """ray.init for a sweep; returns a description of what it connected to."""
    import ray

    if address is None:
        ray.init(address="local", num_cpus=cpus or os.cpu_count(), include_dashboard=False,
                 logging_level=logging.WARNING, log_to_driver=True)
        where = "local Ray on this machine"
    else:
        check_address(address)
        excludes = list(WORKING_DIR_EXCLUDES)
        try:
            excludes.append(Path(out).resolve().relative_to(REPO_ROOT).as_posix())
        except ValueError:
            pass  # the output folder is outside the repository
        try:
            ray.init(address=address, logging_level=logging.WARNING, log_to_driver=True,
                     runtime_env={"working_dir": str(REPO_ROOT), "excludes": excludes})
        except (ConnectionError, RuntimeError, ValueError) as exc:
            raise UserError(f"cannot connect to the Ray cluster at {address}: {str(exc).splitlines()[0]}") from None
        where = f"Ray cluster at {address}"
    resources = ray.cluster_resources()
    nodes = [n for n in ray.nodes() if n.get("Alive")]
    return {"where": where, "address": address, "cpus": int(resources.get("CPU", 0)), "nodes": len(nodes),
            "hosts": sorted({n.get("NodeManagerHostname", "?") for n in nodes}),
            "node_ids": sorted(n["NodeID"] for n in nodes)}


def shutdown() -> None:
    import ray

    if ray.is_initialized():
        ray.shutdown()


def _cpu_model() -> str:
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or "unknown"


def _memory_gib() -> float | None:
    try:
        for line in Path("/proc/meminfo").read_text().splitlines():
            if line.startswith("MemTotal:"):
                return round(int(line.split()[1]) / 2**20, 1)
    except (OSError, ValueError):
        pass
    return None


def _git(*args: str) -> str | None:
    """Read-only git queries (the commit the sweep ran from); None outside a checkout."""
    try:
        res = subprocess.run(["git", *args], cwd=REPO_ROOT, capture_output=True, text=True, timeout=5)
    except (OSError, subprocess.TimeoutExpired):
        return None
    return res.stdout.strip() if res.returncode == 0 else None


def describe_machine() -> dict:
    import numpy
    import torch

    try:
        import ray

        ray_version = ray.__version__
    except ImportError:
        ray_version = None
    commit = _git("rev-parse", "HEAD")
    # changed or new files in the code and configs (not in runs/, which holds results)
    dirty = _git("status", "--porcelain", "--", "ism_lab", "static_configs")
    return {"host": socket.gethostname(), "platform": platform.platform(), "cpu": _cpu_model(),
            "cpu_count": os.cpu_count(), "memory_gib": _memory_gib(), "python": sys.version.split()[0],
            "torch": torch.__version__, "numpy": numpy.__version__, "ray": ray_version,
            "git_commit": commit, "git_dirty": bool(dirty) if dirty is not None else None}
