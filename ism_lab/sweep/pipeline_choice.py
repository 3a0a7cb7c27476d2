"""Which `ppo.pipeline` a sweep's trials train with when nobody said: the faster on the
machine `reproduce` runs on, in agent steps per second summed over the machine.

A sync trial keeps one core busy, an async one two (the learner and its collector), so
on C cores a sweep runs C sync trials or C/2 async ones at a time. Async gains on one
run at most (collect + update) / max(collect, update), under 2x, so two sync trials side
by side are the faster per two cores unless a measurement on this machine says
otherwise; and where there are fewer trials than pairs of cores, sync would leave cores
idle, so async is faster. In order:

    1. the sweep says (its file, --set ppo.pipeline=..., or the trials already in --out:
       a sweep never mixes the two)                                   -> that
    2. fewer than 2 CPUs (--cpus 1, or a one-core machine)            -> sync
    3. `ism-lab bench pipeline` measured this machine (cached)        -> its faster
    4. no more trials to train than pairs of CPUs                     -> async
    5. otherwise                                                      -> sync

The cache is one JSON file per user, keyed by machine (host, CPU model, cores):
$ISM_LAB_CACHE_DIR, else $XDG_CACHE_HOME/ism-lab, else ~/.cache/ism-lab.
"""

from __future__ import annotations

import json
import os
import platform
import socket
import time
from pathlib import Path

from ism_lab.files import atomic_write_text

CACHE_FILE = "pipeline_bench.json"


def cache_path() -> Path:
    root = os.environ.get("ISM_LAB_CACHE_DIR")
    if root:
        return Path(root) / CACHE_FILE
    xdg = os.environ.get("XDG_CACHE_HOME") or str(Path.home() / ".cache")
    return Path(xdg) / "ism-lab" / CACHE_FILE


def machine_key() -> str:
    cpu = platform.processor() or "unknown"
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    return f"{socket.gethostname()} | {cpu} | {os.cpu_count()} cores"


def read_measurement() -> dict | None:
    """This machine's last `bench pipeline` result, or None (none, or unreadable)."""
    try:
        data = json.loads(cache_path().read_text())
    except (OSError, ValueError):
        return None
    entry = data.get(machine_key()) if isinstance(data, dict) else None
    return entry if isinstance(entry, dict) and entry.get("faster") in ("sync", "async") else None


def write_measurement(result: dict) -> Path:
    """Keep `result` (with "faster": "sync" | "async") as this machine's measurement."""
    path = cache_path()
    try:
        data = json.loads(path.read_text())
        data = data if isinstance(data, dict) else {}
    except (OSError, ValueError):
        data = {}
    data[machine_key()] = {**result, "measured": time.strftime("%Y-%m-%d %H:%M:%S %z")}
    path.parent.mkdir(parents=True, exist_ok=True)
    atomic_write_text(path, json.dumps(data, indent=1) + "\n")
    return path


def choose_pipeline(
    *, explicit: str | None, cpus: int | None, address: str | None, trials_to_train: int
) -> tuple[str, str]:
    """(pipeline, why) by the rules above; `explicit`: what the sweep itself says."""
    if explicit is not None:
        return explicit, "as the sweep says"
    if address is not None:
        return "sync", (
            "on a Ray cluster (--ray-address), whose machines this one cannot measure; "
            "--set ppo.pipeline=async to overlap"
        )
    cores = cpus or os.cpu_count() or 1
    if cores < 2:
        return "sync", f"{cores} CPU: nothing to overlap collection with"
    measured = read_measurement()
    if measured is not None:
        return measured["faster"], (
            f"the faster on this machine by `ism-lab bench pipeline` "
            f"({measured.get('measured', '?')}: two sync trials "
            f"{measured.get('sync_pair_steps_per_s', 0):,.0f} agent steps/s against one "
            f"async {measured.get('async_one_steps_per_s', 0):,.0f}, per two cores)"
        )
    if trials_to_train <= cores // 2:
        return "async", (
            f"{trials_to_train} trial(s) to train on {cores} CPUs: sync would leave cores idle "
            "(not measured here: `ism-lab bench pipeline`)"
        )
    return "sync", (
        f"{trials_to_train} trials on {cores} CPUs: one sync trial per core beats one async trial per "
        "two cores (not measured here: `ism-lab bench pipeline`)"
    )
