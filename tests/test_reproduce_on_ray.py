"""`ism-lab reproduce` on a local Ray (more than one CPU): the sweep trains and
evaluates the same numbers as in its own process (one CPU, test_reproduce.py), and a
trial that fails there is reported while the rest finish."""

import json
import subprocess
import sys
from pathlib import Path

import pytest

from ism_lab.cli import main
from tests.sweep_helpers import EVAL_STEPS, read_csv

REPO = Path(__file__).resolve().parent.parent


def reproduce(*args):
    res = subprocess.run(
        [sys.executable, "-m", "ism_lab", "reproduce", "--quick", "--cpus", "2", *args],
        capture_output=True,
        text=True,
        timeout=600,
        cwd=REPO,
    )
    assert res.returncode == 0, res.stdout[-3000:] + res.stderr[-3000:]
    return res.stdout


@pytest.mark.slow
def test_on_ray_and_in_this_process_a_sweep_writes_the_same_folder(tmp_path, theatre_sweep):
    """`--cpus 1` runs the tasks in this process, without Ray (theatre_sweep is made so);
    on a local Ray the same sweep trains and evaluates the same numbers: metrics, policy
    tensors and evaluation rows, and the theatre's catalog describes both alike."""
    import torch

    from ism_lab.theatre.catalog import scan
    from theatre_fixtures import SWEEP_ARGV

    out = tmp_path / "ray"
    log = reproduce(*SWEEP_ARGV[1:], "--out", str(out))  # --quick and --cpus 2 come with reproduce()
    assert "local Ray on this machine: 2 CPUs" in log
    here = json.loads((theatre_sweep / "sweep.json").read_text())["invocations"][0]
    assert here["cluster"]["where"] == "this process (one CPU, so no Ray)"
    timing = {"wall_time", "steps_per_s"}
    for trial in ("open_local_seed0", "open_shared_seed0"):
        a, b = out / "runs" / trial, theatre_sweep / "runs" / trial
        strip = lambda rows: [{k: v for k, v in r.items() if k not in timing} for r in rows]  # noqa: E731
        assert strip(read_csv(a / "metrics.csv")) == strip(read_csv(b / "metrics.csv")), trial
        pa, pb = (torch.load(f / "policy.pt", map_location="cpu", weights_only=False) for f in (a, b))
        assert pa["model"].keys() == pb["model"].keys()
        assert all(torch.equal(pa["model"][k], pb["model"][k]) for k in pa["model"]), trial
    for folder in ("runs/open_local_seed0", "runs/open_shared_seed0", "baselines/open_seed0"):
        rows = [json.loads((root / folder / "eval.json").read_text())["rows"] for root in (out, theatre_sweep)]
        assert rows[0] == rows[1] and rows[0], folder
    keep = (
        "name",
        "kind",
        "layout",
        "mode",
        "encoder",
        "network",
        "comm",
        "occlusion",
        "seed",
        "n_robots",
        "steps",
        "status",
    )
    describe = lambda entries: [{k: e.row()[k] for k in keep} for e in entries]  # noqa: E731
    assert describe(scan([out])) == describe(scan([theatre_sweep]))


@pytest.mark.slow
def test_a_failing_trial_is_reported_and_the_rest_finish(tmp_path, quick_trial, capsys):
    out = tmp_path / "out"
    run = quick_trial(out, "open", "local", 0, stop_at=2048)
    run.checkpoints()[-1].write_bytes(b"not a checkpoint")
    rc = main(
        [
            "reproduce",
            "--quick",
            "--cpus",
            "2",
            "--layouts",
            "open",
            "--modes",
            "local",
            "--seeds",
            "1",
            "--out",
            str(out),
            *EVAL_STEPS,
        ]
    )
    stdout = capsys.readouterr().out
    assert rc == 1, stdout
    assert "failed open_local_seed0" in stdout and "1 task(s) failed: open_local_seed0" in stdout
    assert f"checkpoint {run.path}/checkpoints/" in stdout  # our copy named, not the task's
    assert "is corrupt" in (run.path / "error.txt").read_text()
    assert json.loads((out / "baselines" / "open_seed0" / "eval.json").read_text())["rows"]  # the rest ran
    assert "not finished: open_local_seed0" in (out / "REPORT.md").read_text()


@pytest.mark.slow
def test_a_sigterm_on_ray_stops_the_sweep_and_records_it(tmp_path):
    """SIGTERM (a closed session, `kill`) while a sweep runs on a local Ray: the driver
    stops as on Ctrl+C, shuts Ray down and records the interruption and its wall time.
    (ray.init installs a handler of its own that aborted the driver: the sweep's record
    then had neither, and its report summed the wall time of the other invocations only.)"""
    import os
    import signal
    import threading
    import time

    import ray

    from ism_lab.sweep.config import load_sweep
    from ism_lab.sweep.driver import run_sweep

    out = tmp_path / "out"
    sweep = load_sweep(quick=True, layouts=["open"], modes=["local"], seeds=1, steps=1024)

    def terminate_once_a_task_has_started():
        while not (out / "runs" / "open_local_seed0").exists() and not (out / "baselines").exists():
            time.sleep(0.05)
        os.kill(os.getpid(), signal.SIGTERM)

    threading.Thread(target=terminate_once_a_task_has_started, daemon=True).start()
    with pytest.raises(KeyboardInterrupt):
        run_sweep(sweep, out, cpus=2, echo=lambda line: None)
    last = json.loads((out / "sweep.json").read_text())["invocations"][-1]
    assert last["interrupted"] is True and last["wall_s"] > 0
    assert not ray.is_initialized()
