"""`--logger`: a run logs to TensorBoard, csv, Weights & Biases (offline) and MLflow (its
local file store) under the same metric names, with the resolved config and the summary
as the run's parameters and the checkpoints and policy as artifacts; a resumed run goes
on in the same tracked runs; a sweep logs every trial as its own run, grouped by the
sweep's name, tagged with layout, mode and seed (ism_lab/rl/loggers.py)."""

import csv
import importlib.util
import json
import struct
from pathlib import Path

import pytest

from ism_lab.cli import main
from ism_lab.rl.runs import TB_TAGS

EXTRAS = all(importlib.util.find_spec(m) is not None for m in ("wandb", "mlflow"))
needs_extras = pytest.mark.skipif(
    not EXTRAS, reason="needs the extras wandb and mlflow: pip install -e '.[wandb,mlflow]'"
)
SMALL = [
    "--set",
    "ppo.buffer_size=256",
    "--set",
    "ppo.batch_size=128",
    "--set",
    "ppo.time_horizon=32",
    "--set",
    "ppo.n_envs=2",
    "--set",
    "ppo.summary_freq=256",
    "--set",
    "ppo.checkpoint_interval=256",
    "--set",
    "ppo.torch_threads=1",
    "--quiet",
]


@pytest.fixture
def offline(tmp_path, monkeypatch):
    """A folder to run in, W&B offline and MLflow's default store (no server either way)."""
    monkeypatch.chdir(tmp_path)
    for var in ("WANDB_MODE", "MLFLOW_TRACKING_URI", "WANDB_API_KEY"):
        monkeypatch.delenv(var, raising=False)
    monkeypatch.setenv("WANDB_SILENT", "true")
    return tmp_path


def wandb_records(run_dir: Path) -> list:
    """Every record of a W&B offline run file (the LevelDB log format wandb writes: a 7-byte
    file header, 32 KiB blocks of chunks with a 7-byte header each)."""
    from wandb.proto import wandb_internal_pb2 as pb

    data = next(run_dir.glob("wandb/offline-run-*/run-*.wandb")).read_bytes()
    assert data[:4] == b":W&B"
    pos, records, parts = 7, [], b""
    while pos + 7 <= len(data):
        left = 32768 - pos % 32768
        if left < 7:
            pos += left
            continue
        _crc, length, kind = struct.unpack("<IHB", data[pos : pos + 7])
        if kind == 0 and length == 0:
            pos += left  # the block's zero padding
            continue
        parts += data[pos + 7 : pos + 7 + length]
        pos += 7 + length
        if kind in (1, 4):  # a FULL record, or the LAST chunk of one
            rec = pb.Record()
            rec.ParseFromString(parts)
            records.append(rec)
            parts = b""
    return records


def _wandb_items(records, kind: str) -> list[dict]:
    out = []
    for r in records:
        if r.WhichOneof("record_type") == kind:
            items = {"history": r.history.item, "summary": r.summary.update, "config": r.config.update}[kind]
            out.append({(i.key or "/".join(i.nested_key)): json.loads(i.value_json) for i in items})
    return out


def _mlflow(tmp_path: Path):
    import os

    from mlflow.tracking import MlflowClient

    os.environ.setdefault("MLFLOW_ALLOW_FILE_STORE", "true")
    return MlflowClient(tracking_uri=(tmp_path / "runs" / "mlruns").resolve().as_uri())


def _tensorboard_tags(run_dir: Path) -> dict[str, list[int]]:
    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

    acc = EventAccumulator(str(run_dir))
    acc.Reload()
    return {tag: [e.step for e in acc.Scalars(tag)] for tag in acc.Tags()["scalars"]}


@needs_extras
def test_every_logger_gets_the_same_metrics_params_summary_and_artifacts(offline):
    assert (
        main(
            [
                "train",
                "--steps",
                "512",
                "--run-dir",
                "runs/a",
                "--logger",
                "tensorboard",
                "csv",
                "--logger",
                "wandb,mlflow",
                "--seed",
                "3",
                *SMALL,
            ]
        )
        == 0
    )
    run = offline / "runs" / "a"
    summary = json.loads((run / "summary.json").read_text())
    assert summary["status"] == "completed"

    tb = _tensorboard_tags(run)
    with open(run / "scalars.csv", newline="") as f:
        rows = list(csv.DictReader(f))
    assert [int(r["step"]) for r in rows] == [256, 512]
    logged = {t for t in TB_TAGS.values() if rows[0][t] != ""}
    assert set(tb) == logged and {"Policy/Entropy", "Losses/Value Loss"} <= logged
    assert all(steps == [256, 512] for steps in tb.values())

    client = _mlflow(offline)
    ids = json.loads((run / "trackers.json").read_text())
    ml = client.get_run(ids["mlflow"]["run_id"])
    assert ml.info.status == "FINISHED" and ml.info.run_name == "a"
    assert set(ml.data.metrics) == logged
    assert [m.step for m in client.get_metric_history(ml.info.run_id, "Policy/Entropy")] == [256, 512]
    assert abs(ml.data.metrics["Policy/Entropy"] - float(rows[1]["Policy/Entropy"])) < 1e-9
    assert ml.data.params["ppo.buffer_size"] == "256" and ml.data.params["layout"] == "open"
    assert {k: ml.data.tags[k] for k in ("layout", "mode", "seed", "group")} == {
        "layout": "open",
        "mode": "shared",
        "seed": "3",
        "group": "default",
    }
    assert ml.data.tags["summary.status"] == "completed" and ml.data.tags["summary.steps"] == "512"
    assert client.get_experiment(ml.info.experiment_id).name == "default"
    files = {a.path for a in client.list_artifacts(ml.info.run_id)}
    assert {"checkpoints", "policy", "summary.json"} <= files
    assert {a.path for a in client.list_artifacts(ml.info.run_id, "checkpoints")} == {
        "checkpoints/ckpt_000000000256.pt",
        "checkpoints/ckpt_000000000512.pt",
    }

    records = wandb_records(run)
    history = _wandb_items(records, "history")
    assert [h["steps"] for h in history] == [256, 512]
    assert {k for k in history[0] if not k.startswith("_") and k != "steps"} == logged
    summary_w = {k: v for s in _wandb_items(records, "summary") for k, v in s.items()}
    assert summary_w["summary/status"] == "completed" and summary_w["summary/steps"] == 512
    (head,) = [r.run for r in records if r.WhichOneof("record_type") == "run"][:1]
    config = {i.key: json.loads(i.value_json) for i in head.config.update}
    assert config["ppo.buffer_size"] == 256 and config["seed"] == 3 and config["layout"] == "open"
    assert head.run_id == ids["wandb"]["id"] and head.run_group == "default" and head.display_name == "a"
    assert set(head.tags) == {"layout:open", "mode:shared", "seed:3"} and head.project == "ism-lab"
    # each checkpoint as it is saved (the last one again when the run closes: the same
    # file, which W&B keeps as the same version), and the final policy
    artifacts = [r.artifact for r in records if r.WhichOneof("record_type") == "artifact"]
    assert {a.type for a in artifacts} == {"checkpoint", "policy"}
    assert sum(a.type == "checkpoint" for a in artifacts) >= 2 and sum(a.type == "policy" for a in artifacts) == 1

    # a resume goes on in the same tracked runs, from where the run's files say
    assert (
        main(["train", "--run-dir", "runs/a", "--resume", "--steps", "768", "--logger", "csv,mlflow", "--quiet"]) == 0
    )
    assert json.loads((run / "trackers.json").read_text())["mlflow"] == ids["mlflow"]
    steps = [m.step for m in client.get_metric_history(ml.info.run_id, "Policy/Entropy")]
    assert steps == [256, 512, 768] and client.get_run(ml.info.run_id).data.tags["summary.steps"] == "768"
    with open(run / "scalars.csv", newline="") as f:
        assert [int(r["step"]) for r in csv.DictReader(f)] == [256, 512, 768]


def test_an_unknown_or_missing_logger_is_one_clear_message(offline, capsys, monkeypatch):
    assert main(["train", "--steps", "256", "--run-dir", "runs/x", "--logger", "neptune", *SMALL]) == 2
    assert "unknown logger 'neptune'; use one or more of: tensorboard, csv, wandb, mlflow" in capsys.readouterr().err
    real = importlib.util.find_spec
    monkeypatch.setattr(importlib.util, "find_spec", lambda name, *a: None if name == "wandb" else real(name, *a))
    assert main(["train", "--steps", "256", "--run-dir", "runs/x", "--logger", "wandb", *SMALL]) == 2
    assert "--logger wandb needs the optional extra 'wandb': pip install 'ism_lab[wandb]'" in capsys.readouterr().err
    assert not (offline / "runs" / "x").exists()  # refused before the run folder is made


@needs_extras
@pytest.mark.slow
def test_a_sweep_logs_each_trial_as_its_own_run_grouped_by_the_sweep(offline):
    out = offline / "sweep"
    assert (
        main(
            [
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
                "512",
                "--eval-steps",
                "100",
                "--cpus",
                "1",
                "--out",
                str(out),
                "--logger",
                "mlflow",
            ]
        )
        == 0
    )
    import os

    from mlflow.tracking import MlflowClient

    os.environ.setdefault("MLFLOW_ALLOW_FILE_STORE", "true")
    client = MlflowClient(tracking_uri=(out / "runs" / "mlruns").resolve().as_uri())
    experiment = client.get_experiment_by_name("paper_quick")
    runs = client.search_runs([experiment.experiment_id])
    assert sorted(r.info.run_name for r in runs) == ["open_local_seed0", "open_shared_seed0"]
    assert sorted(
        (r.data.tags["layout"], r.data.tags["mode"], r.data.tags["seed"], r.data.tags["group"]) for r in runs
    ) == [("open", "local", "0", "paper_quick"), ("open", "shared", "0", "paper_quick")]
    assert all(r.info.status == "FINISHED" and "Policy/Entropy" in r.data.metrics for r in runs)
    assert (out / "REPORT.md").is_file()
