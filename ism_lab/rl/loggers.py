"""The trackers a run logs to, chosen by the experiment's `log.loggers` (`--logger` on
train, reproduce and serve): TensorBoard (the default, as always), csv, Weights & Biases
and MLflow (the last two as the optional extras `wandb` and `mlflow`). docs/PACKAGE.md.

Every tracker gets the same things under the same names:
    scalars    each metrics row's values under their TensorBoard tags (runs.TB_TAGS, the
               names ML-Agents writes), at the row's agent step count
    params     the resolved experiment config, flattened (`ppo.learning_rate`), as the
               run's parameters (W&B: its config; MLflow: its params), and the run summary
               when the run ends (W&B: its summary; MLflow: tags `summary.*` and
               summary.json, since an MLflow param never changes)
    artifacts  each checkpoint and the final policy, where the tracker keeps files
               (W&B artifacts, MLflow run artifacts)
    identity   the run's name (its folder), its group (the experiment's name; a sweep
               trial's is the sweep's name) and tags layout, mode and seed

Offline first: W&B runs in offline mode unless WANDB_MODE says otherwise (`wandb sync`
uploads later), its files in the run folder (WANDB_DIR: elsewhere); MLflow writes to
MLFLOW_TRACKING_URI, else to a local file store `mlruns/` beside the run folder
(`mlflow ui --backend-store-uri file:runs/mlruns`). A sweep points all its trials at its
own runs/ folder (`shared_stores`). Ids are kept in the run folder's trackers.json, so a
resumed run goes on in the same tracked run.
"""

from __future__ import annotations

import csv
import importlib.util
import json
import os
import time
import uuid
import warnings
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Iterator, Literal, Sequence, cast

from ism_lab.errors import UserError
from ism_lab.files import atomic_write_text, json_ready

TRACKERS_FILE = "trackers.json"
SCALARS_CSV = "scalars.csv"
EXTRAS = {"wandb": ("wandb", "wandb"), "mlflow": ("mlflow", "mlflow")}  # logger -> (module, extra)
MLFLOW_DIR = "mlruns"
WandbMode = Literal["online", "offline", "disabled", "shared"]  # what wandb.init takes as mode


def check_loggers(names: Sequence[str]) -> None:
    """Refuse a tracker whose package is not installed, before anything is written."""
    for name in names:
        if name in EXTRAS and importlib.util.find_spec(EXTRAS[name][0]) is None:
            raise UserError(
                f"--logger {name} needs the optional extra {EXTRAS[name][1]!r}: "
                f"pip install 'ism_lab[{EXTRAS[name][1]}]'"
            )


# what points a tracker somewhere: a user's own settings win; a sweep sets the rest for its
# trials (`shared_stores`), which train in folders of their own and send the files back
STORE_VARS = ("MLFLOW_TRACKING_URI", "MLFLOW_ALLOW_FILE_STORE", "WANDB_DIR", "WANDB_MODE")


@contextmanager
def shared_stores(root: Path) -> Iterator[None]:
    """While a sweep runs: every trial's W&B files and MLflow runs go to `root` (the
    sweep's runs/ folder: wandb/ and mlruns/), unless the user's environment says where."""
    mine = {"MLFLOW_TRACKING_URI": (Path(root) / MLFLOW_DIR).resolve().as_uri(), "WANDB_DIR": str(Path(root).resolve())}
    added = {k: v for k, v in mine.items() if k not in os.environ}
    os.environ.update(added)
    try:
        yield
    finally:
        for key in added:
            os.environ.pop(key, None)


def store_env() -> dict[str, str]:
    """The STORE_VARS this process has, for workers it starts (Ray's runtime_env)."""
    return {k: os.environ[k] for k in STORE_VARS if k in os.environ}


def flatten(data: dict, prefix: str = "") -> dict[str, Any]:
    out: dict[str, Any] = {}
    for key, value in data.items():
        if isinstance(value, dict):
            out.update(flatten(value, f"{prefix}{key}."))
        else:
            out[f"{prefix}{key}"] = value
    return out


@dataclass
class RunInfo:
    """What every tracker is told about a run when it opens."""

    path: Path  # the run folder
    name: str  # the run's name: its folder's
    group: str  # the experiment's (or the sweep's) name
    tags: dict[str, str]  # layout, mode, seed
    params: dict[str, Any]  # the resolved config, flattened
    project: str  # the W&B project
    resume_from: int | None  # a resumed run: the first step it rewrites, else None

    @classmethod
    def of(cls, cfg, path: Path, name: str, resume_from: int | None) -> "RunInfo":
        return cls(
            Path(path),
            name,
            cfg.name,
            {"layout": Path(cfg.layout).stem, "mode": cfg.mode, "seed": str(cfg.seed)},
            flatten(cfg.model_dump(mode="json")),
            cfg.log.project,
            resume_from,
        )

    def ids(self) -> dict:
        try:
            return json.loads((self.path / TRACKERS_FILE).read_text())
        except (OSError, json.JSONDecodeError):
            return {}

    def keep_id(self, tracker: str, value: dict) -> None:
        atomic_write_text(self.path / TRACKERS_FILE, json.dumps({**self.ids(), tracker: value}, indent=2) + "\n")


class TensorBoardTracker:
    def __init__(self, info: RunInfo):
        from torch.utils.tensorboard import SummaryWriter

        # purge_step makes TensorBoard drop events a resumed run is about to rewrite
        self.writer = SummaryWriter(log_dir=str(info.path), purge_step=info.resume_from)

    def scalars(self, step: int, values: dict[str, float]) -> None:
        for tag, value in values.items():
            self.writer.add_scalar(tag, value, step)
        self.writer.flush()

    def text(self, step: int, tag: str, text: str) -> None:
        self.writer.add_text(tag, text, step)
        self.writer.flush()

    def artifact(self, path: Path, kind: str) -> None:
        pass  # TensorBoard keeps no files; they are in the run folder

    def finish(self, summary: dict, ok: bool) -> None:
        self.writer.close()


class CsvTracker:
    """scalars.csv in the run folder: a `step` column, then one column per TensorBoard tag
    (metrics.csv, always written, has the columns' own names)."""

    def __init__(self, info: RunInfo, tags: list[str]):
        self.path, self.columns = info.path / SCALARS_CSV, ["step", *tags]
        if info.resume_from is not None and self.path.is_file():
            with open(self.path, newline="") as f:
                keep = [
                    r for r in csv.DictReader(f) if r.get("step", "").isdigit() and int(r["step"]) < info.resume_from
                ]
            self._write_all(keep)

    def _write_all(self, rows: list[dict]) -> None:
        import io

        out = io.StringIO()
        w = csv.DictWriter(out, fieldnames=self.columns, extrasaction="ignore")
        w.writeheader()
        w.writerows(rows)
        atomic_write_text(self.path, out.getvalue())

    def scalars(self, step: int, values: dict[str, float]) -> None:
        if not self.path.is_file():
            self._write_all([])
        with open(self.path, "a", newline="") as f:
            csv.DictWriter(f, fieldnames=self.columns, extrasaction="ignore").writerow({"step": step, **values})
            f.flush()
            os.fsync(f.fileno())

    def artifact(self, path: Path, kind: str) -> None:
        pass  # the files are in the run folder beside scalars.csv

    def finish(self, summary: dict, ok: bool) -> None:
        pass  # summary.json is in the run folder


class WandbTracker:
    def __init__(self, info: RunInfo):
        import wandb

        self.wandb = wandb
        run_id = info.ids().get("wandb", {}).get("id") or uuid.uuid4().hex[:12]
        self.run = wandb.init(
            project=info.project,
            name=info.name,
            group=info.group,
            id=run_id,
            resume="allow",
            tags=[f"{k}:{v}" for k, v in info.tags.items()],
            config=info.params,
            dir=None if "WANDB_DIR" in os.environ else str(info.path),
            mode=cast(WandbMode, os.environ.get("WANDB_MODE") or "offline"),  # W&B checks the value
            reinit="create_new",
            settings=wandb.Settings(silent=True, console="off"),
        )
        info.keep_id("wandb", {"id": run_id, "project": info.project, "dir": self.run.dir})
        # the agent step is the x axis of every chart (a resumed run goes back in steps)
        self.run.define_metric("steps")
        self.run.define_metric("*", step_metric="steps")
        self.name = info.name

    def scalars(self, step: int, values: dict[str, float]) -> None:
        self.run.log({**values, "steps": step})

    def artifact(self, path: Path, kind: str) -> None:
        art = self.wandb.Artifact(f"{self.run.id}-{kind}", type=kind)
        art.add_file(str(path))
        self.run.log_artifact(art)

    def finish(self, summary: dict, ok: bool) -> None:
        self.run.summary.update({f"summary/{k}": v for k, v in flatten(json_ready(summary)).items()})
        self.run.finish(exit_code=0 if ok else 1)


class MlflowTracker:
    ARTIFACT_DIRS = {"checkpoint": "checkpoints", "policy": "policy", "video": "videos"}

    def __init__(self, info: RunInfo):
        from mlflow.entities import Param
        from mlflow.tracking import MlflowClient

        uri = os.environ.get("MLFLOW_TRACKING_URI") or (info.path.parent / MLFLOW_DIR).resolve().as_uri()
        if uri.startswith("file:"):
            # the file store needs no server nor database and takes a sweep's parallel
            # trials; MLflow 3 keeps it (in maintenance) behind this switch
            os.environ.setdefault("MLFLOW_ALLOW_FILE_STORE", "true")
        self.client = MlflowClient(tracking_uri=uri)
        kept = info.ids().get("mlflow", {})
        if kept.get("tracking_uri") == uri and kept.get("run_id"):
            self.run_id = kept["run_id"]
            self.client.update_run(self.run_id, status="RUNNING")
        else:
            experiment = self._experiment(info.group)
            self.run_id = self.client.create_run(
                experiment, run_name=info.name, tags={**info.tags, "group": info.group}
            ).info.run_id
            info.keep_id("mlflow", {"tracking_uri": uri, "run_id": self.run_id})
        have = self.client.get_run(self.run_id).data.params  # a param is set once: a resume adds new ones only
        params = [Param(k, str(v)[:6000]) for k, v in info.params.items() if k not in have]
        for i in range(0, len(params), 100):  # MLflow's most params per batch
            self.client.log_batch(self.run_id, params=params[i : i + 100])

    def _experiment(self, name: str) -> str:
        for _ in range(3):  # parallel trials of a sweep may create it at once
            found = self.client.get_experiment_by_name(name)
            if found is not None:
                return found.experiment_id
            try:
                return self.client.create_experiment(name)
            except Exception:
                time.sleep(0.2)
        raise UserError(f"MLflow: cannot create or find the experiment {name!r}")

    def scalars(self, step: int, values: dict[str, float]) -> None:
        from mlflow.entities import Metric

        now = int(time.time() * 1000)
        self.client.log_batch(self.run_id, metrics=[Metric(tag, v, now, step) for tag, v in values.items()])

    def artifact(self, path: Path, kind: str) -> None:
        self.client.log_artifact(self.run_id, str(path), self.ARTIFACT_DIRS.get(kind, kind))

    def finish(self, summary: dict, ok: bool) -> None:
        flat = flatten(json_ready(summary))
        for key, value in flat.items():
            self.client.set_tag(self.run_id, f"summary.{key}", str(value)[:5000])
        self.client.log_dict(self.run_id, json_ready(summary), "summary.json")
        self.client.set_terminated(self.run_id, "FINISHED" if ok else "FAILED")


class Trackers:
    """The run's trackers together. A tracker that fails after it opened is dropped with
    a warning (and a line in train.log): training and the run folder go on."""

    def __init__(self, names: Sequence[str], info: RunInfo, tags: list[str], log=None):
        check_loggers(names)
        makers = {
            "tensorboard": lambda: TensorBoardTracker(info),
            "csv": lambda: CsvTracker(info, tags),
            "wandb": lambda: WandbTracker(info),
            "mlflow": lambda: MlflowTracker(info),
        }
        self.log = log
        self.open: dict[str, Any] = {}
        for name in names:
            self.open[name] = makers[name]()

    def _each(self, what: str, *args) -> None:
        for name, tracker in list(self.open.items()):
            self._each_one(name, tracker, what, *args)

    def _each_one(self, name: str, tracker, what: str, *args) -> None:
        try:
            getattr(tracker, what)(*args)
        except Exception as exc:  # a tracker's failure must not end the training
            message = f"logger {name} failed ({type(exc).__name__}: {exc}); it logs no more in this run"
            warnings.warn(message, stacklevel=4)
            if self.log is not None:
                self.log(message)
            del self.open[name]

    def scalars(self, step: int, values: dict[str, float]) -> None:
        self._each("scalars", int(step), values)

    def artifact(self, path: Path, kind: str) -> None:
        self._each("artifact", Path(path), kind)

    def text(self, step: int, tag: str, text: str) -> None:
        """A line of text at a step, for the trackers that show text (TensorBoard's Text tab);
        the others have it in the run folder (events.jsonl)."""
        for name, tracker in list(self.open.items()):
            if hasattr(tracker, "text"):
                self._each_one(name, tracker, "text", int(step), tag, text)

    def finish(self, summary: dict | None) -> None:
        summary = summary or {}
        self._each("finish", summary, summary.get("status") in ("completed", "stopped", "running"))
        self.open = {}
