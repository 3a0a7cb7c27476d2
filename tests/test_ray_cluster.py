"""`ism-lab reproduce --ray-address` on a real Ray cluster: a head and a second node on
127.0.0.1, started with `ray start` as on two machines, each with a temporary directory
of its own, so they share no files with each other or with the driver. The tasks run
on the cluster's nodes, every run folder, table and figure comes back into --out on the
driver, and a rerun skips them all. The cluster is stopped at the end, pass or fail."""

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

REPO = Path(__file__).resolve().parent.parent
RAY = Path(sys.executable).with_name("ray")
# The nodes' own address. `ray start` reads 127.0.0.1 as "this machine" and swaps in the
# machine's outward address; another loopback address it keeps, so every connection
# between the nodes and the driver stays on the loopback interface. (The GCS listens on
# all interfaces, so the driver reaches it at 127.0.0.1:PORT as the user would.)
NODE_IP = "127.0.0.2"


class RayNode:
    """One `ray start --block`: in a session of its own, so that at the end every
    process it started (GCS, raylet, workers, agents) can be found and stopped."""

    def __init__(self, name: str, args: list[str], env: dict):
        self.name, self.args, self.env = name, args, env
        self.proc = self.temp = None
        self.sessions: list[int] = []
        # `ray start` gives its raylet 30 s to register, a fixed wait that a loaded
        # 2-core machine can miss; a node that did not come up is started again
        for attempt in range(3):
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
                [str(RAY), "start", "--block", "--temp-dir", str(self.temp), "--node-ip-address", NODE_IP,
                 "--num-cpus", "1", "--object-store-memory", str(100 * 2**20), "--disable-usage-stats",
                 "--dashboard-agent-listen-port", str(free_port()), "--dashboard-agent-grpc-port", str(free_port()),
                 "--runtime-env-agent-port", str(free_port()), "--metrics-export-port", str(free_port()),
                 *self.args], stdout=out, stderr=subprocess.STDOUT, env=self.env, start_new_session=True)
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


def reproduce(args: list[str], cwd: Path, env: dict) -> str:
    res = subprocess.run([sys.executable, "-m", "ism_lab", "reproduce", "--quick", "--layouts", "open",
                          "--modes", "local", "shared", "--seeds", "1", *args],
                         cwd=cwd, env=env, capture_output=True, text=True, timeout=900)
    assert res.returncode == 0, res.stdout[-4000:] + res.stderr[-4000:]
    return res.stdout


@pytest.mark.slow
def test_reproduce_on_a_two_node_cluster(tmp_path):
    env = {k: v for k, v in os.environ.items() if not k.startswith("RAY_")}
    env["RAY_USAGE_STATS_ENABLED"] = "0"
    port = free_port()
    nodes: list[RayNode] = []
    try:
        nodes.append(RayNode("head", ["--head", "--port", str(port), "--include-dashboard", "false",
                                      "--ray-client-server-port", str(free_port())], env))
        nodes.append(RayNode("node", ["--address", f"127.0.0.1:{port}"], env))

        # the driver runs elsewhere and names its output folder relative to where it is
        driver = tmp_path / "driver"
        driver.mkdir()
        address = f"127.0.0.1:{port}"
        log = reproduce(["--ray-address", address, "--out", "../out"], driver, env)
        out = tmp_path / "out"
        assert "3 tasks into ../out: 0 finished before, 3 to start" in log and "done 3/3" in log, log

        sweep = json.loads((out / "sweep.json").read_text())
        cluster = sweep["invocations"][-1]["cluster"]
        assert cluster["where"] == f"Ray cluster at {address}"
        assert cluster["nodes"] == 2 and cluster["cpus"] == 2, cluster
        # every task ran on a node of the cluster, and both nodes took work (one CPU each,
        # three tasks): the second node, which shares no folder with anyone, got the code
        # from Ray and sent its files back
        folders = [out / "runs" / "open_local_seed0", out / "runs" / "open_shared_seed0", out / "baselines" / "open_seed0"]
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

        # a rerun plans from the folder, skips everything and needs no cluster
        before = {p: p.stat().st_mtime_ns for p in out.rglob("*") if p.is_file() and "runs" in p.parts}
        log = reproduce(["--ray-address", address, "--out", "../out"], driver, env)
        assert "3 finished before, 0 to start, 0 to resume" in log and "Ray cluster" not in log, log
        assert {p: p.stat().st_mtime_ns for p in before} == before
    finally:
        for node in reversed(nodes):
            node.stop()
    assert not any(node.processes() for node in nodes)
