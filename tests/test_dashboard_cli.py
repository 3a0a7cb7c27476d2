"""`ism-lab serve` as a user runs it: local by default, remote only when asked, the
printed URL serves the GUI, and SIGTERM stops it cleanly with a checkpoint saved."""

import json
import os
import signal
import subprocess
import sys
import urllib.request
from pathlib import Path

import pytest
import yaml

from ism_lab.cli import main
from ism_lab.commands.serve import check_host
from ism_lab.errors import UserError
from tests.dashboard_helpers import full_pipes_between, free_port, wait_for, write_tiny_experiment

REPO = Path(__file__).resolve().parent.parent


def test_binding_beyond_localhost_needs_allow_remote(capsys):
    check_host("127.0.0.1", False)
    check_host("localhost", False)
    with pytest.raises(UserError, match="--allow-remote"):
        check_host("0.0.0.0", False)
    check_host("0.0.0.0", True)
    assert "anyone who can reach this port can control training" in capsys.readouterr().err
    assert main(["serve", "--host", "0.0.0.0"]) == 2
    assert "pass --allow-remote" in capsys.readouterr().err
    assert main(["serve", "--robots", "17"]) == 2
    assert "team_size" in capsys.readouterr().err


def test_serve_prints_its_url_serves_the_gui_and_stops_on_sigterm(tmp_path):
    cfg = tmp_path / "dashboard.yaml"
    cfg.write_text(
        yaml.safe_dump({"experiment": str(write_tiny_experiment(tmp_path)), "runs_dir": str(tmp_path / "runs")})
    )
    port = free_port()
    proc = subprocess.Popen(
        [sys.executable, "-m", "ism_lab", "serve", "--config", str(cfg), "--port", str(port)],
        cwd=REPO,
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
        env={**os.environ, "PYTHONUNBUFFERED": "1"},
    )
    lines: list[str] = []
    try:

        def url():
            line = proc.stdout.readline()
            lines.append(line)
            return line.split("dashboard at ")[1].split()[0] if "dashboard at " in line else None

        address = wait_for(url, timeout=90, what="the URL line")
        assert address == f"http://127.0.0.1:{port}"
        html = urllib.request.urlopen(address, timeout=30).read().decode()
        assert "<html" in html.lower()
        wait_for(lambda: list((tmp_path / "runs").glob("shared_open_*/metrics.csv")), what="training to run")
    finally:
        proc.send_signal(signal.SIGTERM)
        out = proc.communicate(timeout=60)[0]
    assert proc.returncode == 0, "".join(lines) + out
    assert "stopping" in out
    run = next((tmp_path / "runs").glob("shared_open_*"))
    assert list((run / "checkpoints").glob("ckpt_*.pt")) and "stopped" in (run / "summary.json").read_text()


def _children(pid: int) -> list[int]:
    kids = []
    for p in filter(str.isdigit, os.listdir("/proc")):
        try:
            with open(f"/proc/{p}/stat") as f:
                if int(f.read().rsplit(")", 1)[1].split()[1]) == pid:
                    kids.append(int(p))
        except (OSError, ValueError, IndexError):
            continue
    return kids


def _alive(pid: int) -> bool:
    try:
        with open(f"/proc/{pid}/stat") as f:
            return f.read().rsplit(")", 1)[1].split()[0] != "Z"
    except OSError:
        return False


def test_a_trainer_whose_server_was_killed_stops_itself_and_keeps_a_checkpoint(tmp_path):
    """kill -9 of `ism-lab serve` leaves no orphan trainer burning the CPU: the trainer
    notices, saves and exits, even when its messages had filled the pipe to the server
    (a hung server, then killed); the run can be resumed from what it saved."""
    cfg = tmp_path / "dashboard.yaml"
    cfg.write_text(
        yaml.safe_dump(
            {
                "experiment": str(write_tiny_experiment(tmp_path)),
                "runs_dir": str(tmp_path / "runs"),
                "weights_every_s": 0.2,
            }
        )
    )
    proc = subprocess.Popen(
        [sys.executable, "-m", "ism_lab", "serve", "--config", str(cfg), "--port", str(free_port())],
        cwd=REPO,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    try:
        wait_for(
            lambda: list((tmp_path / "runs").glob("shared_open_*/metrics.csv")), timeout=120, what="training to run"
        )
        # the trainer is the server's child that is in a session of its own
        trainer = wait_for(lambda: [k for k in _children(proc.pid) if os.getsid(k) == k], what="the trainer")[0]
        os.kill(proc.pid, signal.SIGSTOP)  # hung: reads nothing while the trainer sends weights
        wait_for(lambda: full_pipes_between(proc.pid, trainer), what="the trainer's pipe to the hung server to fill")
    finally:
        os.kill(proc.pid, signal.SIGKILL)
        proc.wait(30)
    try:
        wait_for(lambda: not _alive(trainer), timeout=60, what="the orphaned trainer to exit")
    finally:
        if _alive(trainer):
            os.kill(trainer, signal.SIGKILL)
    run = next((tmp_path / "runs").glob("shared_open_*"))
    assert list((run / "checkpoints").glob("ckpt_*.pt"))
    assert "stopped" in (run / "summary.json").read_text()


def _serve(tmp_path: Path) -> subprocess.Popen:
    cfg = tmp_path / "dashboard.yaml"
    cfg.write_text(
        yaml.safe_dump(
            {
                "experiment": str(write_tiny_experiment(tmp_path)),
                "runs_dir": str(tmp_path / "runs"),
                "weights_every_s": 0.2,
            }
        )
    )
    return subprocess.Popen(
        [sys.executable, "-m", "ism_lab", "serve", "--config", str(cfg), "--port", str(free_port())],
        cwd=REPO,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )


def _trainers(pid: int) -> list[int]:
    """The server's trainer processes: its spawned children (not the resource tracker)."""
    out = []
    for kid in _children(pid):
        try:
            cmd = Path(f"/proc/{kid}/cmdline").read_bytes()
        except OSError:
            continue
        if b"spawn_main" in cmd:
            out.append(kid)
    return out


def _all_gone(pids: set[int], what: str) -> None:
    try:
        wait_for(lambda: not any(_alive(p) for p in pids), timeout=90, what=what)
    finally:
        for p in pids:
            if _alive(p):
                os.kill(p, signal.SIGKILL)


def test_sigterm_then_sigkill_a_second_later_leaves_no_process(tmp_path):
    """A service manager's stop: SIGTERM, and SIGKILL when the server has not gone
    within a second. Whatever the trainer was doing then (saving, sending, exiting),
    nothing the server started stays behind."""
    proc = _serve(tmp_path)
    started = set()
    try:
        wait_for(
            lambda: list((tmp_path / "runs").glob("shared_open_*/metrics.csv")), timeout=120, what="training to run"
        )
        started = set(_children(proc.pid))
        assert _trainers(proc.pid)
        proc.send_signal(signal.SIGTERM)
        try:
            proc.wait(timeout=1.0)  # a service manager's grace period
        except subprocess.TimeoutExpired:
            pass
    finally:
        started |= set(_children(proc.pid))
        proc.kill()
        proc.wait(30)
    _all_gone(started, "every process of the killed server to exit")


def test_sigkill_before_the_trainer_is_up_leaves_no_process(tmp_path):
    """Killed while its trainer is still starting (importing torch): the trainer must
    not take the init process for its server and train on forever."""
    proc = _serve(tmp_path)
    try:
        trainer = wait_for(lambda: _trainers(proc.pid), timeout=120, every=0.02, what="the trainer to be spawned")[0]
        started = set(_children(proc.pid)) | {trainer}
    finally:
        proc.kill()
        proc.wait(30)
    _all_gone(started, "the trainer of a server killed at its start to exit")


# Drives one real trainer process the way the server does, reading none of its messages
# (a server stuck in its own stop), then sends "stop" and dies a second later.
STOP_THEN_DIE = """
import os, signal, sys
from pathlib import Path
from ism_lab.config import load_experiment
from ism_lab.dashboard.trainer_process import TrainerProcess
exp = load_experiment(sys.argv[1])
trainer = TrainerProcess("shared", {"experiment": exp.model_dump(mode="json"), "runs_root": sys.argv[2],
                                    "weights_every_s": 0.0, "running": True})
print(trainer.process.pid, flush=True)
from tests.dashboard_helpers import pipe_is_full, wait_for
wait_for(lambda: list(Path(sys.argv[2]).glob("*/metrics.csv")), timeout=120, what="training to run")
# more weights than the pipe holds are waiting to be sent
wait_for(lambda: pipe_is_full(trainer.messages._reader.fileno()), what="the trainer's pipe to fill")
trainer.send("stop")
# it had its stop and saved (then it waits to flush into the pipe nobody reads)
wait_for(lambda: "stopped" in "".join(p.read_text() for p in Path(sys.argv[2]).glob("*/summary.json")),
         what="the trainer to save and close its run")
os.kill(os.getpid(), signal.SIGKILL)
"""


def test_a_trainer_told_to_stop_whose_server_then_dies_exits(tmp_path):
    """The orphan the issue found: the trainer had its stop command and saved, but at
    exit waited forever to flush messages into a pipe nobody would read again."""
    runs = tmp_path / "runs"
    driver = subprocess.Popen(
        [sys.executable, "-c", STOP_THEN_DIE, str(write_tiny_experiment(tmp_path)), str(runs)],
        cwd=REPO,
        stdout=subprocess.PIPE,
        text=True,
    )
    trainer = int(driver.stdout.readline())
    try:
        assert driver.wait(180) == -signal.SIGKILL
    finally:
        if driver.poll() is None:
            driver.kill()
    _all_gone({trainer}, "the stopped trainer of a dead server to exit")
    run = next(runs.glob("shared_open_*"))
    assert list((run / "checkpoints").glob("ckpt_*.pt")) and "stopped" in (run / "summary.json").read_text()


def test_bench_dashboard_measures_training_with_and_without_a_viewer(tmp_path):
    """`ism-lab bench dashboard` (the figure behind "training keeps 80% of headless with a
    viewer"): windows without and with a viewer, each with the trainer's steps/s and what
    the viewer received; refuses bad flags with a message."""
    out = tmp_path / "bench.json"
    r = subprocess.run(
        [
            sys.executable,
            "-m",
            "ism_lab",
            "bench",
            "dashboard",
            "--viewer",
            "wire",
            "--window",
            "1.5",
            "--rounds",
            "1",
            "--no-reference",
            "--set",
            f"experiment={write_tiny_experiment(tmp_path)}",
            "--json",
            str(out),
        ],
        cwd=REPO,
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert r.returncode == 0, r.stdout + r.stderr
    assert "median train steps/s: no viewer" in r.stdout
    report = json.loads(out.read_text())
    without, with_viewer = report["windows"]
    assert without["viewer"] is None and with_viewer["viewer"] == "wire"
    assert without["train_steps_per_s"] > 0 and with_viewer["train_steps_per_s"] > 0
    assert with_viewer["viewer_scene_updates_per_s"] > 1  # the scene really streamed to it
    assert report["summary"]["one_viewer_vs_no_viewer"] > 0
    assert main(["bench", "dashboard", "--rounds", "0"]) == 2
