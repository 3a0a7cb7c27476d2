"""The soak command's short version: dashboard + real training + browser clients that
come and go; no errors, training never stalls, the report is complete."""

import json
import shutil
import subprocess
import sys

import pytest

from tests.dashboard_helpers import write_tiny_experiment

pytestmark = pytest.mark.browser


@pytest.mark.skipif(not shutil.which("chromium"), reason="needs Debian's chromium")
def test_short_soak_has_no_errors_and_training_never_stalls(tmp_path):
    exp = write_tiny_experiment(tmp_path)
    out = tmp_path / "soak.json"
    # 24 s after the warm-up (at least 5 s, and until the trainer's first steps): one
    # client at a time, each held 1 s, so five or so come, act and go. A page opening
    # beside another one that draws its scene in software WebGL takes 15-20 s on two
    # cores, one opening alone about 3 s; two browsers at once are
    # test_dashboard_browser.py's test_several_browsers_each_with_its_own_camera.
    r = subprocess.run(
        [
            sys.executable,
            "-m",
            "ism_lab",
            "soak",
            "--minutes",
            "0.4",
            "--clients",
            "1",
            "--experiment",
            str(exp),
            "--hold",
            "1",
            "--warmup",
            "5",
            "--json",
            str(out),
        ],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert r.returncode == 0, r.stdout + r.stderr
    assert "result: OK" in r.stdout
    report = json.loads(out.read_text())
    assert report["clients_opened"] >= 3 and report["clients_closed"] == report["clients_opened"]
    assert report["actions"] + len(report["client_timeouts"]) >= 3
    assert not report["server_errors"] and not report["client_errors"]
    assert not report["stalled"] and report["steps_end"] > report["steps_start"]
    assert report["memory_start_mb"] > 50 and report["samples"]
    # the growth is told apart: the server's and the trainers' (by the same rule)
    assert report["memory_growth_mb"] == pytest.approx(report["memory_end_mb"] - report["memory_start_mb"])
    assert {"server_growth_mb", "trainers_growth_mb"} <= report.keys()
