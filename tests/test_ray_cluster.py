"""`ism-lab reproduce --ray-address` on a real Ray cluster, started the way a user with
two machines starts one: a head on this machine's own network address (not loopback) and
a second node, each with `ray start` and a temporary directory of its own, so they share
no files with each other or with the driver; and, as Ray 2.61 asks before a head may
start at all, a token made with `ray get-auth-token --generate` and copied to every node
and to the driver (RAY_AUTH_TOKEN_PATH). The token lives in the test's own folder and
nothing is written into a home directory. The tasks run on the cluster's nodes, every
run folder, table and figure comes back into --out on the driver, and a rerun skips them
all. The cluster is stopped at the end, pass or fail."""

import ipaddress
import json
import os
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import pytest

from ism_lab.bench.headless_browser import free_port, wait_for
from tests.sweep_helpers import EVAL_STEPS

REPO = Path(__file__).resolve().parent.parent
RAY = Path(sys.executable).with_name("ray")


def own_address() -> str:
    """This machine's address as Ray finds it for `ray start` (the interface of its
    default route), or a skip where it has none but loopback."""
    from ray._private.services import get_node_ip_address

    ip = get_node_ip_address()
    if ipaddress.ip_address(ip).is_loopback:
        pytest.skip(
            f"this machine has no network address but loopback ({ip}); a head on another address is "
            "what the test is for"
        )
    return ip


def make_token(folder: Path, env: dict) -> Path:
    """`ray get-auth-token --generate` as a user runs it on the head. It writes only to
    HOME/.ray/auth_token (it will not create the file RAY_AUTH_TOKEN_PATH names), so
    it runs with a HOME of the test's own."""
    home = folder / "token-home"
    home.mkdir()
    res = subprocess.run(
        [str(RAY), "get-auth-token", "--generate"],
        env={**env, "HOME": str(home)},
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert res.returncode == 0, res.stderr
    token = home / ".ray" / "auth_token"
    assert len(res.stdout.strip()) >= 32 and token.read_text().strip() == res.stdout.strip()
    return token


class RayNode:
    """One `ray start --block`: in a session of its own, so that at the end every
    process it started (GCS, raylet, workers, agents) can be found and stopped."""

    def __init__(self, name: str, ip: str, args: list[str], env: dict):
        self.name, self.ip, self.args, self.env = name, ip, args, env
        self.proc = self.temp = None
        self.sessions: list[int] = []
        # `ray start` gives its raylet 30 s to register, a fixed wait that a loaded
        # 2-core machine can miss; a node that did not come up is started again
        for _attempt in range(3):
            self._start()
            if self._wait_started():
                return
            said = self.log.read_text()
            self._stop_processes()
        raise AssertionError(f"ray start {name} did not come up in 3 tries; the last said:\n{said[-3000:]}")

    def _start(self) -> None:
        # a short path: Ray's unix sockets live under it and their paths must stay short
        self.temp = Path(tempfile.mkdtemp(prefix=f"ism-{self.name}-", dir="/tmp"))
        self.log = self.temp / "ray_start.log"
        with open(self.log, "w") as out:
            self.proc = subprocess.Popen(
                [
                    str(RAY),
                    "start",
                    "--block",
                    "--temp-dir",
                    str(self.temp),
                    "--node-ip-address",
                    self.ip,
                    "--num-cpus",
                    "1",
                    "--object-store-memory",
                    str(100 * 2**20),
                    "--disable-usage-stats",
                    "--dashboard-agent-listen-port",
                    str(free_port()),
                    "--dashboard-agent-grpc-port",
                    str(free_port()),
                    "--runtime-env-agent-port",
                    str(free_port()),
                    "--metrics-export-port",
                    str(free_port()),
                    *self.args,
                ],
                stdout=out,
                stderr=subprocess.STDOUT,
                env=self.env,
                start_new_session=True,
            )
        self.sessions.append(self.proc.pid)

    def _wait_started(self) -> bool:
        def outcome():
            text = self.log.read_text()
            if "Ray runtime started" in text:
                return "up"
            return "exited" if self.proc.poll() is not None else None

        return wait_for(outcome, timeout=240, every=0.5, what=f"ray start ({self.log})") == "up"

    def processes(self) -> list[int]:
        """Every live process of the sessions this node started."""
        out = []
        for pid in filter(str.isdigit, os.listdir("/proc")):
            try:
                if os.getsid(int(pid)) in self.sessions:
                    out.append(int(pid))
            except OSError:
                continue
        return out

    def _stop_processes(self) -> None:
        """SIGTERM: `ray start` shuts its processes down; then SIGKILL whatever is left."""
        if self.proc.poll() is None:
            self.proc.send_signal(signal.SIGTERM)
            try:
                self.proc.wait(60)
            except subprocess.TimeoutExpired:
                pass
        end = time.monotonic() + 10
        while self.processes() and time.monotonic() < end:
            time.sleep(0.5)
        for pid in self.processes():
            try:
                os.kill(pid, signal.SIGKILL)
            except OSError:
                pass
        if self.proc.poll() is None:
            self.proc.wait(10)
        shutil.rmtree(self.temp, ignore_errors=True)

    def stop(self) -> None:
        self._stop_processes()


def reproduce(args: list[str], cwd: Path, env: dict, code: int = 0) -> subprocess.CompletedProcess:
    # trials of 2,048 steps (one checkpoint, then the end) and the short evaluation: the
    # test is about where the tasks run and what comes back, not about their numbers
    res = subprocess.run(
        [
            sys.executable,
            "-m",
            "ism_lab",
            "reproduce",
            "--quick",
            "--layouts",
            "open",
            "--modes",
            "local",
            "shared",
            "--seeds",
            "1",
            "--steps",
            "2048",
            *EVAL_STEPS,
            *args,
        ],
        cwd=cwd,
        env=env,
        capture_output=True,
        text=True,
        timeout=900,
    )
    assert res.returncode == code, res.stdout[-4000:] + res.stderr[-4000:]
    return res


@pytest.mark.slow
def test_reproduce_on_a_two_node_cluster(tmp_path):
    ip = own_address()
    base = {k: v for k, v in os.environ.items() if not k.startswith("RAY_")}
    base["RAY_USAGE_STATS_ENABLED"] = "0"
    # the user's home as every process here sees it: Ray must leave it alone
    home = tmp_path / "home"
    home.mkdir()
    base["HOME"] = str(home)
    token = make_token(tmp_path, base)

    def machine(name: str) -> dict:
        """What a user sets on each machine: the token, copied there, and token mode
        (Ray 2.61's default, set all the same)."""
        copy = tmp_path / f"{name}.token"
        shutil.copyfile(token, copy)
        return {**base, "RAY_AUTH_MODE": "token", "RAY_AUTH_TOKEN_PATH": str(copy)}

    port = free_port()
    address = f"{ip}:{port}"
    nodes: list[RayNode] = []
    t0 = time.monotonic()
    try:
        nodes.append(
            RayNode(
                "head",
                ip,
                [
                    "--head",
                    "--port",
                    str(port),
                    "--include-dashboard",
                    "false",
                    "--ray-client-server-port",
                    str(free_port()),
                ],
                machine("head"),
            )
        )
        nodes.append(RayNode("node", ip, ["--address", address], machine("node")))
        print(f"cluster up in {time.monotonic() - t0:.0f} s")

        # the driver runs elsewhere and names its output folder relative to where it is
        driver = tmp_path / "driver"
        driver.mkdir()
        out = tmp_path / "out"
        # without the cluster's token, or with another, the driver is turned away at once
        for env, needle in (
            (base, "this machine has no Ray token"),
            ({**base, "RAY_AUTH_TOKEN": "0" * 64}, "Authentication token is missing or incorrect"),
        ):
            err = reproduce(["--ray-address", address, "--out", "../out"], driver, env, code=2).stderr.strip()
            assert err.startswith(f"ism-lab reproduce: error: cannot connect to the Ray cluster at {address}: ")
            assert needle in err and "RAY_AUTH_TOKEN_PATH" in err and len(err.splitlines()) == 1, err
            assert not out.exists()

        t1 = time.monotonic()
        log = reproduce(["--ray-address", address, "--out", "../out"], driver, machine("driver")).stdout
        print(f"sweep on the cluster in {time.monotonic() - t1:.0f} s")
        assert "3 tasks into ../out: 0 finished before, 3 to start" in log and "done 3/3" in log, log

        sweep = json.loads((out / "sweep.json").read_text())
        cluster = sweep["invocations"][-1]["cluster"]
        assert cluster["where"] == f"Ray cluster at {address}"
        assert cluster["nodes"] == 2 and cluster["cpus"] == 2, cluster
        # every task ran on a node of the cluster, and both nodes took work (one CPU each,
        # three tasks): the second node, which shares no folder with anyone, got the code
        # from Ray and sent its files back
        folders = [
            out / "runs" / "open_local_seed0",
            out / "runs" / "open_shared_seed0",
            out / "baselines" / "open_seed0",
        ]
        ran_on = {json.loads((f / "task.json").read_text())["node"] for f in folders}
        assert ran_on == set(cluster["node_ids"]), (ran_on, cluster)

        for run in folders[:2]:
            assert (run / "policy.pt").is_file() and (run / "config.yaml").is_file() and (run / "eval.json").is_file()
            assert json.loads((run / "summary.json").read_text())["status"] == "completed"
            assert list((run / "checkpoints").glob("ckpt_*.pt"))
        assert json.loads((folders[2] / "eval.json").read_text())["rows"]
        for name in ("runs", "evaluations", "table1", "table2", "claims"):
            assert (out / "tables" / f"{name}.csv").stat().st_size > 0
        for name in ("fig3_training_curves.png", "fig4_score_per_robot.png"):
            assert (out / "figures" / name).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
        report = (out / "REPORT.md").read_text()
        assert f"Ran on: Ray cluster at {address}" in report and "2 trained to the end" in report

        # a rerun plans from the folder, skips everything and starts no task
        before = {p: p.stat().st_mtime_ns for p in out.rglob("*") if p.is_file() and "runs" in p.parts}
        log = reproduce(["--ray-address", address, "--out", "../out"], driver, machine("driver")).stdout
        assert "3 finished before, 0 to start, 0 to resume" in log and "Ray cluster" not in log, log
        assert {p: p.stat().st_mtime_ns for p in before} == before
    finally:
        for node in reversed(nodes):
            node.stop()
    assert not any(node.processes() for node in nodes)
    # the token stayed where the test put it: no process wrote one (or anything) into ~/.ray
    assert not (home / ".ray").exists()
    print(f"two-node test: {time.monotonic() - t0:.0f} s from the first `ray start`")
