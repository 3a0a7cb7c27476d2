"""`ism-lab reproduce`: the sweep plans from its output folder (skip, resume, evaluate
only), refuses bad input with one message, and --quick runs the whole pipeline (in this
process with one CPU, on a local Ray with more, the same numbers): every number of the
report traceable to the run folder it came from, and a rerun retrains nothing."""

import hashlib
import json
from pathlib import Path

import pytest

from ism_lab.cli import main
from ism_lab.errors import UserError
from ism_lab.sweep.plan import plan
from ism_lab.sweep.config import load_sweep
from ism_lab.sweep.trial import safe_relpath, write_files
from tests.sweep_helpers import EVAL_STEPS, read_csv

REPO = Path(__file__).resolve().parent.parent


# ----------------------------------------------------------------------------- bad input


@pytest.mark.parametrize(
    "argv, needle",
    [
        (["--layouts", "nowhere"], "unknown layout 'nowhere'; available:"),
        (["--modes", "local", "hybrid"], "unknown mode 'hybrid'"),
        (["--seeds", "0"], "--seeds must be at least 1"),
        (["--steps", "-5"], "--steps must be at least 1"),
        (["--ray-address", "not an address"], "bad --ray-address"),
        (["--ray-address", "127.0.0.1:1"], "cannot reach a Ray cluster at 127.0.0.1:1"),
        (["--config", "static_configs/experiments/paper.yaml"], "either --quick or --config"),
    ],
)
def test_bad_input_is_one_clear_message(argv, needle, capsys, tmp_path):
    assert main(["reproduce", "--quick", "--out", str(tmp_path / "out"), *argv]) == 2
    err = capsys.readouterr().err.strip()
    assert needle in err and len(err.splitlines()) == 1 and "Traceback" not in err
    assert not (tmp_path / "out").exists()  # refused before anything was written


def test_a_config_that_does_not_validate_names_the_field(tmp_path, capsys):
    bad = tmp_path / "sweep.yaml"
    bad.write_text(
        "name: x\nexperiment: %s\nseeds: 2\neval: {steps: 0}\n" % (REPO / "static_configs/experiments/default.yaml")
    )
    assert main(["reproduce", "--config", str(bad), "--out", str(tmp_path / "o")]) == 2
    assert "eval.steps" in capsys.readouterr().err


# ----------------------------------------------------------------------------- planning


def test_plan_skips_resumes_and_refuses_another_config(tmp_path, quick_trial):
    sweep = load_sweep(quick=True, layouts=["open"], modes=["local", "shared"], seeds=1)
    out = tmp_path / "out"
    assert {t.action for t in plan(sweep, out)} == {"fresh"}
    quick_trial(out, "open", "local", 0, stop_at=2048)
    quick_trial(out, "open", "shared", 0)
    actions = {t.name: (t.action, t.steps_done) for t in plan(sweep, out)}
    assert actions["open_local_seed0"] == ("resume", 2048)
    assert actions["open_shared_seed0"] == ("eval", 4096)  # trained, never evaluated
    assert actions["open_seed0"] == ("fresh", 0)  # the baselines
    # a longer run continues the same trials; a shorter one or another config is refused
    longer = load_sweep(quick=True, layouts=["open"], modes=["local", "shared"], seeds=1, steps=8192)
    assert {t.name: t.action for t in plan(longer, out)}["open_shared_seed0"] == "resume"
    with pytest.raises(UserError, match="more than the 1024 asked for"):
        plan(load_sweep(quick=True, layouts=["open"], modes=["shared"], seeds=1, steps=1024), out)
    other = tmp_path / "other.yaml"
    other.write_text(
        (REPO / "static_configs/experiments/paper_quick.yaml")
        .read_text()
        .replace("ppo.batch_size: 256", "ppo.batch_size: 128")
        .replace("experiment: default.yaml", f"experiment: {REPO / 'static_configs/experiments/default.yaml'}")
    )
    with pytest.raises(UserError, match=r"another config \(ppo.batch_size \(256 there, 128 now\)"):
        plan(load_sweep(other, layouts=["open"], modes=["local"], seeds=1), out)


def test_files_from_a_task_stay_in_their_folder(tmp_path):
    for bad in ("../escape.txt", "/etc/passwd", "a/../../b", ""):
        with pytest.raises(UserError):
            safe_relpath(bad)
    folder = tmp_path / "run"
    write_files(folder, {"checkpoints/ckpt_000000000512.pt": b"a", "metrics.csv": b"x"})
    write_files(folder, {"checkpoints/ckpt_000000001024.pt": b"b"})
    assert sorted(p.name for p in (folder / "checkpoints").iterdir()) == ["ckpt_000000001024.pt"]
    assert (folder / "metrics.csv").read_bytes() == b"x"


# ----------------------------------------------------------------------------- the quick pipeline


def rewards(run_folder):
    return [float(r["avg_reward"]) for r in read_csv(run_folder / "metrics.csv") if r["avg_reward"] != ""]


def digest(folder):
    return {
        p.relative_to(folder).as_posix(): hashlib.sha256(p.read_bytes()).hexdigest()
        for p in sorted(folder.rglob("*"))
        if p.is_file()
    }


@pytest.mark.slow
def test_quick_reproduce_end_to_end_and_rerun(tmp_path, quick_trial, capsys):
    out = tmp_path / "out"
    # One layout of the two: every step of the pipeline is the same for each, and each
    # layout's trials cost a quarter of a minute here. (The shipped layouts:
    # test_config_layouts.py; a sweep over layouts: test_reproduce_conditions.py.)
    layout = ["--layouts", "open"]
    sweep = load_sweep(quick=True, layouts=["open"])
    # what an earlier, interrupted sweep leaves behind: one trial stopped at its first
    # checkpoint, one trained but not yet evaluated
    stopped = quick_trial(out, "open", "global", 1, stop_at=2048)
    before_stop = read_csv(stopped.metrics_csv)
    quick_trial(out, "open", "shared", 0)

    # one CPU: the tasks one after another in this process (on Ray:
    # test_reproduce_on_ray.py)
    capsys.readouterr()
    assert main(["reproduce", "--quick", *layout, "--cpus", "1", "--out", str(out), *EVAL_STEPS]) == 0
    log = capsys.readouterr().out
    assert "8 tasks" in log and "1 to resume from a checkpoint, 1 to evaluate only" in log
    assert "ETA" in log and "done 8/8" in log

    # the interrupted trial resumed from its checkpoint, keeping what it had
    assert "resumed from ckpt_000000002048.pt" in (stopped.path / "train.log").read_text()
    after = read_csv(stopped.metrics_csv)
    assert after[: len(before_stop)] == before_stop and after[-1]["steps"] == "4096"

    # ----- Table I: every number from the run folders named in its row
    cfg = sweep.config
    k = cfg.report.final_windows
    t1 = read_csv(out / "tables" / "table1.csv")
    assert {(r["layout"], r["method"]) for r in t1} == {(lay, m) for lay in cfg.layouts for m in cfg.modes}
    report = (out / "REPORT.md").read_text()
    for row in t1:
        folders = [out / p for p in row["paths"].split(";")]
        assert len(folders) == cfg.seeds and all((f / "summary.json").is_file() for f in folders)
        per_run = [rewards(f) for f in folders]
        assert float(row["max_avg_reward"]) == pytest.approx(max(max(r) for r in per_run))
        finals = [sum(r[-k:]) / len(r[-k:]) for r in per_run]
        mean = sum(finals) / len(finals)
        assert float(row["final_avg_reward_mean"]) == pytest.approx(mean)
        assert float(row["final_avg_reward_mean_low"]) <= mean <= float(row["final_avg_reward_mean_high"])
        assert f"| {row['layout']} | {row['method_name']} | {float(row['max_avg_reward']):.1f} |" in report

    # ----- Table II: per-episode team numbers from each folder's eval.json
    t2 = read_csv(out / "tables" / "table2.csv")
    assert {int(r["n_robots"]) for r in t2} == {3, 4, 5}
    for row in t2:
        vals = []
        for p in row["paths"].split(";"):
            record = json.loads((out / p / "eval.json").read_text())
            policy = "trained" if row["method"] in cfg.modes else row["method"]
            (hit,) = [
                r
                for r in record["rows"]
                if r["policy"] == policy and r["actions"] == row["actions"] and r["n_robots"] == int(row["n_robots"])
            ]
            vals.append(hit["team_score"] / (hit["steps"] / record["episode_length"]))
        assert float(row["team_score_per_episode"]) == pytest.approx(sum(vals) / len(vals))
        if row["method"] != "local" and row["inc_pct_vs_local"] != "":
            (local,) = [
                r
                for r in t2
                if r["method"] == "local"
                and r["layout"] == row["layout"]
                and r["n_robots"] == row["n_robots"]
                and r["actions"] == (row["actions"] if row["method"] in cfg.modes else cfg.report.actions)
            ]
            base = float(local["team_score_per_episode"])
            assert float(row["inc_pct_vs_local"]) == pytest.approx(100 * (sum(vals) / len(vals) - base) / base)
    baseline_rows = [r for r in t2 if r["method"] in ("random", "greedy")]
    assert baseline_rows and all(r["paths"].startswith("baselines/") for r in baseline_rows)

    # ----- the same numbers in results.json, the figures, and what was run
    results = json.loads((out / "results.json").read_text())
    assert [r["max_avg_reward"] for r in results["table1"]] == pytest.approx([float(r["max_avg_reward"]) for r in t1])
    assert len(results["runs"]) == 6 and not results["missing"]
    for name in ("fig3_training_curves.png", "fig4_score_per_robot.png"):
        png = (out / "figures" / name).read_bytes()
        assert png[:8] == b"\x89PNG\r\n\x1a\n" and len(png) > 10_000
    assert "4,096 agent steps" in report and "seeds 0, 1: 6 trials, 6 trained to the end" in report
    assert "paper_quick.yaml" in report and "## The claim, checked" in report

    # ----- a rerun retrains nothing, starts no Ray, and changes no run folder
    runs_before = {d: digest(out / d) for d in ("runs", "baselines")}
    capsys.readouterr()
    assert main(["reproduce", "--quick", *layout, "--cpus", "2", "--out", str(out), *EVAL_STEPS]) == 0
    log = capsys.readouterr().out
    assert "8 finished before, 0 to start, 0 to resume" in log and "Ray" not in log
    assert {d: digest(out / d) for d in ("runs", "baselines")} == runs_before
    assert len(json.loads((out / "sweep.json").read_text())["invocations"]) == 2


def test_an_interrupted_sweep_in_this_process_keeps_its_checkpoint_and_resumes(tmp_path):
    """SIGTERM (as Ctrl+C) while a trial trains in the sweep's own process (`--cpus 1`):
    the trainer stops before its temporary folder goes, the interruption is recorded, no
    task is marked failed, and a rerun resumes the trial from its last mirrored checkpoint."""
    import os
    import signal
    import threading
    import time

    from ism_lab.sweep.driver import run_sweep

    out = tmp_path / "out"
    sweep = load_sweep(quick=True, layouts=["open"], modes=["local"], seeds=1)

    alive_before_the_signal = []

    def terminate_after_the_first_checkpoint():
        while not list(out.glob("runs/*/checkpoints/*.pt")):
            time.sleep(0.01)
        # a moment for the mirror to finish: the signal then finds the driver waiting
        # for the trainer's next event, inside the task (the trial needs ~1.5 s more)
        time.sleep(0.3)
        # what a SIGKILL here would leave: the time the invocation had run, to a heartbeat
        alive_before_the_signal.append(json.loads((out / "sweep.json").read_text())["invocations"][-1].get("alive_s"))
        os.kill(os.getpid(), signal.SIGTERM)  # the driver's handler: KeyboardInterrupt in this thread

    threading.Thread(target=terminate_after_the_first_checkpoint, daemon=True).start()
    with pytest.raises(KeyboardInterrupt):
        run_sweep(sweep, out, cpus=1, echo=lambda line: None, heartbeat_s=0.0)
    trial = out / "runs" / "open_local_seed0"
    assert alive_before_the_signal[0] > 0, alive_before_the_signal
    assert not (trial / "error.txt").exists()
    assert json.loads((out / "sweep.json").read_text())["invocations"][-1]["interrupted"] is True
    assert {t.name: (t.action, t.steps_done) for t in plan(sweep, out)}["open_local_seed0"] == ("resume", 2048)
