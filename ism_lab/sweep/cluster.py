"""Where a sweep runs: a local Ray on this machine's cores, or an existing Ray cluster
(`--ray-address`), and a description of the machine for the report.

On a cluster the workers get this repository as Ray's working_dir (code and layouts,
without .venv, runs or checkpoints), so they need only the same Python packages
installed, not a copy of the project or a shared filesystem; from an installed package
(no checkout) they need ism_lab itself installed, at the same version. Workers look up a
layout name in the driver's layout folders (ism_lab.layouts.layout_folders), passed as
ISM_LAB_LAYOUTS, since a worker's current folder is not the driver's. A cluster's token (Ray
2.61 asks for one by default) is read by Ray from the driver's environment, as every Ray
process reads it: RAY_AUTH_TOKEN, the file RAY_AUTH_TOKEN_PATH names, ~/.ray/auth_token.
"""

from __future__ import annotations

import ipaddress
import json
import logging
import os
import platform
import re
import socket
import subprocess
import sys
from pathlib import Path

from ism_lab.files import CHECKOUT
from ism_lab.layouts import LAYOUT_PATH_VAR, layout_folders
from ism_lab.rl.loggers import store_env
from ism_lab.errors import UserError

PROBE_TIMEOUT_S = 5.0  # a TCP connect to the head
GCS_TIMEOUT_S = 25.0  # a Ray GCS's answer, Python's start and `import ray` included
# what a cluster's workers do not need from the repository (Ray itself leaves out .git
# and .venv, and files that .gitignore names)
WORKING_DIR_EXCLUDES = [
    "runs",
    "**/__pycache__",
    ".pytest_cache",
    ".hypothesis",
    ".benchmarks",
    "*.pt",
    "*.onnx",
    "*.egg-info",
]
_HOST_RE = re.compile(r"^[A-Za-z0-9_.\-]+$")
_USAGE = (
    "use HOST:PORT, the address `ray start --head` prints (e.g. 10.0.0.5:6379), ray://HOST:PORT "
    "(Ray Client) or auto (a cluster started on this machine)"
)
_START_HEAD = "start the head with `ray start --head` and pass the address it prints"
_checked: set[str] = set()  # addresses that answered as a Ray head in this process

# Run in a child process, so that neither a port that accepts and never answers (ray.init
# waits 40 s per try there, 20 tries) nor a C++ abort of Ray's (a client in token mode
# without a token) can hold or end the command. Prints one JSON line.
_GCS_PROBE = """
import json, sys
def say(**kw):
    print(json.dumps(kw), flush=True)
    sys.exit(0)
try:
    from ray._private.services import canonicalize_bootstrap_address
    from ray._raylet import AuthenticationMode, AuthenticationTokenLoader, GcsClient, get_authentication_mode
    from ray.exceptions import AuthenticationError
except ImportError as exc:  # another Ray: its own ray.init says what is wrong
    say(skip=str(exc))
print(json.dumps({"imported": True}), flush=True)
try:
    if get_authentication_mode() == AuthenticationMode.TOKEN and not (
            AuthenticationTokenLoader.instance().has_token(ignore_auth_mode=True)):
        say(error="no token")
    GcsClient(address=canonicalize_bootstrap_address(sys.argv[1])).cluster_id
except AuthenticationError as exc:
    say(error="token", message=str(exc))
except Exception as exc:
    say(error="other", message=f"{type(exc).__name__}: {exc}")
say(ok=True)
"""


def parse_address(address: str) -> tuple[str, int]:
    """(host, port) of HOST:PORT or ray://HOST:PORT, or a UserError saying what is wrong
    with it. A host of digits and dots must be an IPv4 address of four numbers: the
    resolver would read `39` as 0.0.0.39 and `10.5` as 10.0.0.5."""
    rest = address[len("ray://") :] if address.startswith("ray://") else address

    def bad(why: str):
        return UserError(f"bad --ray-address {address!r}: {why}; {_USAGE}")

    host, colon, port = rest.rpartition(":")
    if not colon:
        raise bad("no port")
    if host.startswith("[") and host.endswith("]"):
        try:
            ipaddress.IPv6Address(host[1:-1])
        except ValueError:
            raise bad(f"{host} is not an IPv6 address") from None
        host = host[1:-1]
    elif ":" in host:
        raise bad("an IPv6 address goes in brackets, e.g. [fd00::5]:6379")
    elif not host:
        raise bad("no host")
    elif not _HOST_RE.match(host):
        raise bad(f"{host!r} is not a host name")
    elif re.fullmatch(r"[0-9.]+", host):
        try:
            ipaddress.IPv4Address(host)
        except ValueError:
            raise bad(f"{host} is neither a host name nor an IPv4 address (four numbers, e.g. 10.0.0.39)") from None
    if not port.isdigit():
        raise bad(f"the port {port!r} is not a number" if port else "no port")
    if not 0 < int(port) < 65536:
        raise bad(f"the port {port} is not between 1 and 65535")
    return host, int(port)


def check_address(address: str) -> None:
    """A Ray address is `auto`, HOST:PORT (the head's GCS, usually port 6379) or
    ray://HOST:PORT (Ray Client, usually 10001). Checked here, each step bounded, because
    ray.init keeps retrying an address that does not answer for a quarter of an hour:
    the form, the host's name, a TCP connect, then (not for Ray Client) a Ray GCS's
    answer to this machine's token. Raises a UserError naming the address."""
    if address == "auto" or address in _checked:
        return
    host, port = parse_address(address)
    cannot = f"cannot reach a Ray cluster at {address}"
    try:
        targets = socket.getaddrinfo(host, port, type=socket.SOCK_STREAM)
    except (socket.gaierror, UnicodeError) as exc:
        raise UserError(
            f"{cannot}: the host {host} does not resolve ({getattr(exc, 'strerror', None) or exc}); "
            "check the name, or give the address `ray start --head` prints on the head"
        ) from None
    reason = None
    for family, kind, proto, _, target in targets:
        try:
            with socket.socket(family, kind, proto) as s:
                s.settimeout(PROBE_TIMEOUT_S)
                s.connect(target)
            reason = None
            break
        except TimeoutError:
            reason = f"no answer in {PROBE_TIMEOUT_S:.0f} s"
        except OSError as exc:
            reason = (exc.strerror or str(exc)).lower()
    if reason is not None:
        raise UserError(
            f"{cannot}: nothing answers there ({reason}); {_START_HEAD}, "
            "and check that its port is open from this machine"
        )
    if not address.startswith("ray://"):
        _check_gcs(address, cannot)
    _checked.add(address)


def _probe_gcs(address: str, cannot: str, env: dict | None = None, token_note: str = "") -> dict | None:
    """One run of _GCS_PROBE: its JSON line (None if it printed none and env was given),
    or a UserError when nothing at the address replies as a Ray GCS in GCS_TIMEOUT_S
    (token_note is added to that message)."""
    try:
        res = subprocess.run(
            [sys.executable, "-c", _GCS_PROBE, address],
            capture_output=True,
            text=True,
            timeout=GCS_TIMEOUT_S,
            stdin=subprocess.DEVNULL,
            env=None if env is None else {**os.environ, **env},
        )
    except subprocess.TimeoutExpired as exc:
        said = exc.stdout or ""
        if "imported" not in (said.decode(errors="replace") if isinstance(said, bytes) else said):
            raise UserError(
                f"cannot check the Ray cluster at {address}: `import ray` took more than "
                f"{GCS_TIMEOUT_S:.0f} s on this machine; is it overloaded?"
            ) from None
        raise UserError(
            f"{cannot}: something answers there, but no Ray head replied in {GCS_TIMEOUT_S:.0f} s; "
            f"{_START_HEAD} (the GCS port, 6379 unless --port; not the dashboard's 8265, and "
            f"Ray Client's 10001 takes ray://){token_note}"
        ) from None
    try:
        return json.loads(res.stdout.strip().splitlines()[-1])
    except (IndexError, ValueError):
        if env is not None:
            return None
        # Ray's own lines, not the frames of a C++ stack trace
        lines = [line for line in res.stderr.splitlines() if line.strip() and not line.startswith(("/", "*", " "))]
        last = (lines or [f"exit status {res.returncode}"])[-1]
        raise UserError(f"cannot connect to the Ray cluster at {address}: {last[:300]}") from None


def _check_gcs(address: str, cannot: str) -> None:
    """Something accepts TCP connections at the address: is it a Ray head that takes our token?

    Without a token here the probe stops before it asks the address anything, so it asks
    again with auth disabled: a Ray head answers that at once (refusing it), and what
    does not answer is no Ray head. Both facts are then said, the address first, since a
    token is of no use until the address is a head's."""
    said = _probe_gcs(address, cannot) or {}
    error, message = said.get("error"), said.get("message", "").split(". ")[0]
    if error == "no token":
        _probe_gcs(
            address,
            cannot,
            {"RAY_AUTH_MODE": "disabled"},
            token_note="; this machine also has no Ray token, which a head started with Ray's default "
            "token auth will ask for (RAY_AUTH_TOKEN_PATH, RAY_AUTH_TOKEN or ~/.ray/auth_token)",
        )
        raise UserError(
            f"cannot connect to the Ray cluster at {address}: this machine has no Ray token; copy "
            "the head's (`ray get-auth-token` prints it there) into a file and set "
            "RAY_AUTH_TOKEN_PATH to that file (or RAY_AUTH_TOKEN to the token); a head started with "
            "RAY_AUTH_MODE=disabled needs RAY_AUTH_MODE=disabled here too"
        )
    if error == "token":
        raise UserError(
            f"cannot connect to the Ray cluster at {address}: {message}; every node and this "
            "machine need the token the head was started with (RAY_AUTH_TOKEN_PATH, RAY_AUTH_TOKEN "
            "or ~/.ray/auth_token)"
        )
    if error:
        raise UserError(f"cannot connect to the Ray cluster at {address}: {message[:300]}")


def connect(address: str | None, cpus: int | None, out: Path) -> dict:
    """ray.init for a sweep; returns a description of what it connected to."""
    import ray

    # the driver's layout folders and trackers' stores (rl/loggers.py), for workers on this machine
    env_vars = {LAYOUT_PATH_VAR: os.pathsep.join(map(str, layout_folders())), **store_env()}
    if address is None:
        ray.init(
            address="local",
            num_cpus=cpus or os.cpu_count(),
            include_dashboard=False,
            logging_level=logging.WARNING,
            log_to_driver=True,
            runtime_env={"env_vars": env_vars},
        )
        where = "local Ray on this machine"
    else:
        check_address(address)
        runtime_env: dict = {}
        if CHECKOUT is not None:
            excludes = list(WORKING_DIR_EXCLUDES)
            try:
                excludes.append(Path(out).resolve().relative_to(CHECKOUT).as_posix())
            except ValueError:
                pass  # the output folder is outside the repository
            runtime_env = {"working_dir": str(CHECKOUT), "excludes": excludes}
        try:
            ray.init(address=address, logging_level=logging.WARNING, log_to_driver=True, runtime_env=runtime_env)
        except (ConnectionError, RuntimeError, ValueError) as exc:
            raise UserError(f"cannot connect to the Ray cluster at {address}: {str(exc).splitlines()[0]}") from None
        where = f"Ray cluster at {address}"
    resources = ray.cluster_resources()
    nodes = [n for n in ray.nodes() if n.get("Alive")]
    return {
        "where": where,
        "address": address,
        "cpus": int(resources.get("CPU", 0)),
        "nodes": len(nodes),
        "hosts": sorted({n.get("NodeManagerHostname", "?") for n in nodes}),
        "node_ids": sorted(n["NodeID"] for n in nodes),
    }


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
    if CHECKOUT is None:
        return None
    try:
        res = subprocess.run(["git", *args], cwd=CHECKOUT, capture_output=True, text=True, timeout=5)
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
    return {
        "host": socket.gethostname(),
        "platform": platform.platform(),
        "cpu": _cpu_model(),
        "cpu_count": os.cpu_count(),
        "memory_gib": _memory_gib(),
        "python": sys.version.split()[0],
        "torch": torch.__version__,
        "numpy": numpy.__version__,
        "ray": ray_version,
        "git_commit": commit,
        "git_dirty": bool(dirty) if dirty is not None else None,
    }
