"""Run folders: `runs/<name>/` holds everything one training run writes.

    config.yaml          the resolved experiment config (what `--resume` and `eval` rebuild from)
    metrics.csv          one row per summary window (appended; columns in METRIC_COLUMNS)
    metrics.jsonl        the same rows as JSON lines
    events.out.tfevents* TensorBoard, with ML-Agents' tag names (and scalars.csv, wandb/,
                         trackers.json for the other trackers: ism_lab/rl/loggers.py)
    checkpoints/ckpt_<steps>.pt   every `checkpoint_interval` agent steps, newest few kept
    policy.pt            the final policy (network spec + weights)
    summary.json         status, steps, wall time, final and best average reward
    train.log            warnings (skipped updates, interrupts, resumes)

Whole-file writes are atomic (temp file in the same folder, fsync, os.replace, fsync of
the folder), so a crash or Ctrl+C never leaves a half-written checkpoint or summary.
Checkpoints hold only tensors and plain Python values, so they load with
`torch.load(weights_only=True)`, which executes no code.
"""

from __future__ import annotations

import csv
import io
import json
import os
import re
import time
from pathlib import Path

import yaml

from ism_lab.errors import UserError
from ism_lab.files import atomic_torch_save, atomic_write_text, json_value, read_yaml
from ism_lab.rl.loggers import RunInfo, Trackers

RUNS_ROOT = Path("runs")
CHECKPOINT_FORMAT = "ism-lab-ppo-checkpoint/1"
POLICY_FORMAT = "ism-lab-ppo-policy/1"
_NAME_RE = re.compile(r"^[A-Za-z0-9][A-Za-z0-9._-]{0,127}$")

METRIC_COLUMNS = [
    "steps",
    "wall_time",
    "avg_reward",
    "episode_length",
    "packages",
    "trash_cleaned",
    "robots_shot",
    "trash_touched",
    "episodes",
    "step_reward",
    "policy_loss",
    "value_loss",
    "entropy",
    "approx_kl",
    "clip_fraction",
    "learning_rate",
    "beta",
    "epsilon",
    "skipped_updates",
    "steps_per_s",
    "policy_lag",  # updates between the weights that collected a window's buffers and the learner's (async: 1)
]
# metrics column -> TensorBoard tag (the names ML-Agents writes, so existing dashboards work)
TB_TAGS = {
    "avg_reward": "Environment/Cumulative Reward",
    "episode_length": "Environment/Episode Length",
    "entropy": "Policy/Entropy",
    "learning_rate": "Policy/Learning Rate",
    "policy_loss": "Losses/Policy Loss",
    "value_loss": "Losses/Value Loss",
    "beta": "Policy/Beta",
    "epsilon": "Policy/Epsilon",
    "packages": "Environment/Packages",
    "trash_cleaned": "Environment/Trash Cleaned",
    "step_reward": "Environment/Step Reward",
    "steps_per_s": "Performance/Steps Per Second",
}


def check_run_name(name: str) -> str:
    """A run name is one plain folder name under runs/: no `..`, no slashes, no absolute
    paths. `runs/NAME` is accepted and means NAME. The rule for names that come from a
    browser (the dashboard) or from another node (a sweep's tasks); the command line
    takes any path instead (`RunDir.from_cli`)."""
    raw = str(name).strip()
    if raw.startswith(f"{RUNS_ROOT.as_posix()}/"):
        raw = raw[len(RUNS_ROOT.as_posix()) + 1 :]
    raw = raw.rstrip("/")
    if not raw or ".." in raw or "/" in raw or "\\" in raw or not _NAME_RE.match(raw):
        raise UserError(
            f"invalid run name {name!r}: use one folder name under runs/ made of letters, "
            "digits, '.', '_' or '-' (no '..', no slashes), e.g. --run-dir runs/open_shared_4"
        )
    return raw


def load_torch_file(path: Path, what: str) -> dict:
    """torch.load with weights_only=True; any failure becomes one clear UserError."""
    import torch

    path = Path(path)
    if not path.is_file():
        raise UserError(f"{what} not found: {path}")
    try:
        obj = torch.load(path, map_location="cpu", weights_only=True)
    except Exception as exc:  # truncated, not a torch file, or holds code objects
        text = str(exc).strip()
        first = text.splitlines()[0].split(". ")[0].rstrip(".") if text else type(exc).__name__
        raise UserError(f"{what} {path} is corrupt or not an ism-lab file ({first[:160]})") from None
    if not isinstance(obj, dict):
        raise UserError(f"{what} {path} is not an ism-lab file (top level is {type(obj).__name__})")
    return obj


def _complete(row: dict) -> bool:
    """A CSV row with every column: a line torn by a crash mid-write has fewer (or a
    partial last value, which the caller's float() refuses)."""
    return None not in row and all(v is not None for v in row.values()) and bool(row.get("steps"))


START_CONFIG = "config_start.yaml"  # a run with a schedule: the config it started from


def read_events(run_path: Path) -> list[dict]:
    """A run folder's events.jsonl (empty without one; a line being written is skipped)."""
    path = Path(run_path) / "events.jsonl"
    if not path.is_file():
        return []
    out = []
    for line in path.read_text().splitlines():
        try:
            out.append(json.loads(line))
        except json.JSONDecodeError:
            continue
    return out


def event_text(event: dict) -> str:
    """An event in one line: its kind, then what it says (not when)."""
    details = ", ".join(
        f"{k}={v}" for k, v in event.items() if k not in ("step", "kind", "time", "wall_time", "entry", "source")
    )
    return f"{event.get('kind')}: {details}" if details else str(event.get("kind"))


# ----------------------------------------------------------------------------- the run folder


class RunDir:
    def __init__(self, name: str, root: Path | str | None = None):
        """The run `name` under `root` (default runs/); the name must pass check_run_name."""
        self.name = check_run_name(name)
        self.root = Path(root) if root is not None else RUNS_ROOT
        self.path = self.root / self.name
        self._trackers: Trackers | None = None
        self._summary: dict | None = None

    @classmethod
    def from_cli(cls, text: str | Path) -> "RunDir":
        """The run folder a command line names (`train --run-dir`, `eval --run`,
        `export-onnx --run`). The user owns their disk, so a path is taken as typed
        (`/scratch/exp1`, `../runs/a`), as ML-Agents takes --results-dir; a bare name
        without a slash is a folder under runs/, as it always was."""
        raw = str(text).strip()
        bare = "/" not in raw and raw not in (".", "..") and not raw.startswith("~")
        path = RUNS_ROOT / raw if bare else Path(raw).expanduser()
        if not raw or not path.resolve().name:
            raise UserError(
                f"{str(text)!r} is not a run folder: give a path (e.g. /scratch/exp1, runs/open_shared) "
                "or a name under runs/"
            )
        run = cls.__new__(cls)
        run.name, run.root, run.path = path.resolve().name, path.parent, path
        run._trackers, run._summary = None, None
        return run

    # paths
    @property
    def config_path(self) -> Path:
        return self.path / "config.yaml"

    @property
    def metrics_csv(self) -> Path:
        return self.path / "metrics.csv"

    @property
    def metrics_jsonl(self) -> Path:
        return self.path / "metrics.jsonl"

    @property
    def checkpoint_dir(self) -> Path:
        return self.path / "checkpoints"

    @property
    def policy_path(self) -> Path:
        return self.path / "policy.pt"

    @property
    def summary_path(self) -> Path:
        return self.path / "summary.json"

    @property
    def onnx_path(self) -> Path:
        return self.path / "policy.onnx"

    def exists(self) -> bool:
        return self.config_path.is_file()

    # creation and config
    def create(self, config_dict: dict) -> None:
        """A new run; refuses to touch an existing one."""
        if self.path.exists() and any(self.path.iterdir()):
            raise UserError(
                f"run folder {self.path} already exists; pass --resume to continue it or choose another --run-dir"
            )
        self.path.mkdir(parents=True, exist_ok=True)
        self.checkpoint_dir.mkdir(exist_ok=True)
        self.write_config(config_dict)

    def write_config(self, config_dict: dict) -> None:
        atomic_write_text(self.config_path, yaml.safe_dump(config_dict, sort_keys=False))

    def read_config(self) -> dict:
        if not self.config_path.is_file():
            raise UserError(f"no run at {self.path} (missing {self.config_path.name})")
        return read_yaml(self.config_path)

    def keep_schedule(self, schedule) -> None:
        """A new run that trains with a schedule keeps it (schedule.yaml: its resume runs
        it) and the config it started from (config_start.yaml: config.yaml follows the
        changes as they land)."""
        from ism_lab.interventions.schedule import SCHEDULE_FILE

        schedule.write(self.path / SCHEDULE_FILE)
        atomic_write_text(self.path / START_CONFIG, self.config_path.read_text())

    def read_start_config(self) -> dict:
        """The config the run started from (config.yaml for a run without a schedule)."""
        start = self.path / START_CONFIG
        return read_yaml(start) if start.is_file() else self.read_config()

    # metrics
    def append_metrics(self, row: dict) -> None:
        """One summary window: a CSV row, a JSON line and the trackers' scalars."""
        clean = {k: json_value(row.get(k)) for k in METRIC_COLUMNS}
        new_file = not self.metrics_csv.is_file()
        with open(self.metrics_csv, "a", newline="") as f:
            w = csv.DictWriter(f, fieldnames=METRIC_COLUMNS)
            if new_file:
                w.writeheader()
            w.writerow({k: ("" if v is None else v) for k, v in clean.items()})
            f.flush()
            os.fsync(f.fileno())
        with open(self.metrics_jsonl, "a") as f:
            f.write(json.dumps(clean) + "\n")
            f.flush()
            os.fsync(f.fileno())
        if self._trackers is not None:
            self._trackers.scalars(
                int(row["steps"]),
                {tag: float(clean[col]) for col, tag in TB_TAGS.items() if clean.get(col) is not None},
            )

    def read_metrics(self) -> list[dict]:
        if not self.metrics_csv.is_file():
            return []
        with open(self.metrics_csv, newline="") as f:
            rows = [r for r in csv.DictReader(f) if _complete(r)]
        out = []
        for r in rows:
            try:
                out.append({k: (float(v) if v != "" else float("nan")) for k, v in r.items()})
            except ValueError:
                continue  # a torn line (a crash mid-write) is not a window
        return out

    def truncate_metrics(self, steps: int) -> None:
        """Drop rows past `steps` (a resumed run recomputes them), atomically."""
        if self.metrics_csv.is_file():
            with open(self.metrics_csv, newline="") as f:
                reader = csv.DictReader(f)
                keep = [r for r in reader if _complete(r) and float(r["steps"]) <= steps]
            out = io.StringIO()
            w = csv.DictWriter(out, fieldnames=METRIC_COLUMNS, extrasaction="ignore")
            w.writeheader()
            w.writerows(keep)
            atomic_write_text(self.metrics_csv, out.getvalue())
        if self.metrics_jsonl.is_file():
            lines = []
            for line in self.metrics_jsonl.read_text().splitlines():
                try:
                    if float(json.loads(line)["steps"]) <= steps:
                        lines.append(line)
                except (ValueError, KeyError, TypeError):
                    continue  # a torn last line from a crash
            atomic_write_text(self.metrics_jsonl, "".join(line + "\n" for line in lines))

    # events: the changes made while it trained (a schedule's, the dashboard's)
    @property
    def events_path(self) -> Path:
        return self.path / "events.jsonl"

    def append_event(self, event: dict) -> None:
        """One change as a line of events.jsonl (it names its `step`), and as TensorBoard text."""
        with open(self.events_path, "a") as f:
            f.write(json.dumps(event) + "\n")
        if self._trackers is not None:
            self._trackers.text(int(event.get("step", 0)), "changes", event_text(event))

    def read_events(self) -> list[dict]:
        return read_events(self.path)

    def truncate_events(self, steps: int) -> None:
        """Drop the changes past `steps` (a resumed run makes them again)."""
        if self.events_path.is_file():
            keep = [e for e in self.read_events() if float(e.get("step", 0)) <= steps]
            atomic_write_text(self.events_path, "".join(json.dumps(e) + "\n" for e in keep))

    def open_loggers(self, cfg, purge_step: int | None = None) -> None:
        """The trackers of `cfg.log.loggers` (ism_lab/rl/loggers.py); `purge_step`: a
        resumed run's first step to rewrite."""
        info = RunInfo.of(cfg, self.path, self.name, purge_step)
        self._trackers = Trackers(cfg.log.loggers, info, list(TB_TAGS.values()), log=self.log)

    def close(self) -> None:
        if self._trackers is not None:
            self._trackers.finish(self._summary)
            self._trackers = None

    def log(self, message: str) -> None:
        stamp = time.strftime("%Y-%m-%d %H:%M:%S")
        with open(self.path / "train.log", "a") as f:
            f.write(f"{stamp} {message}\n")

    # checkpoints
    def checkpoint_path(self, steps: int) -> Path:
        return self.checkpoint_dir / f"ckpt_{steps:012d}.pt"

    def checkpoints(self) -> list[Path]:
        """Oldest first (the zero-padded step count sorts as text)."""
        if not self.checkpoint_dir.is_dir():
            return []
        return sorted(self.checkpoint_dir.glob("ckpt_*.pt"))

    def save_checkpoint(self, state: dict, keep: int) -> Path:
        path = self.checkpoint_path(int(state["steps"]))
        atomic_torch_save(path, {"format": CHECKPOINT_FORMAT, **state})
        for old in self.checkpoints()[:-keep]:
            old.unlink(missing_ok=True)
        if self._trackers is not None:
            self._trackers.artifact(path, "checkpoint")
        return path

    def load_last_checkpoint(self) -> tuple[dict, Path]:
        found = self.checkpoints()
        if not found:
            raise UserError(f"run {self.path} has no checkpoint to resume from ({self.checkpoint_dir} is empty)")
        hint = (
            (f"; to resume from the previous one ({found[-2].name}), move this file out of {self.checkpoint_dir}")
            if len(found) > 1
            else ""
        )
        try:
            state = load_torch_file(found[-1], "checkpoint")
        except UserError as exc:
            raise UserError(f"{exc}{hint}") from None
        if state.get("format") != CHECKPOINT_FORMAT:
            raise UserError(
                f"checkpoint {found[-1]} is not an ism-lab PPO checkpoint (format {state.get('format')!r}){hint}"
            )
        return state, found[-1]

    # final policy and summary
    def save_policy(self, policy: dict) -> None:
        atomic_torch_save(self.policy_path, {"format": POLICY_FORMAT, **policy})
        if self._trackers is not None:
            self._trackers.artifact(self.policy_path, "policy")

    def load_policy(self) -> dict:
        """The final policy, or the newest checkpoint of an unfinished run."""
        if self.policy_path.is_file():
            data = load_torch_file(self.policy_path, "policy")
            if data.get("format") != POLICY_FORMAT:
                raise UserError(f"{self.policy_path} is not an ism-lab policy (format {data.get('format')!r})")
            return data
        if self.checkpoints():
            return self.load_last_checkpoint()[0]
        if not self.path.is_dir():
            raise UserError(f"no run at {self.path}")
        raise UserError(f"run {self.path} has no policy.pt and no checkpoint yet")

    def write_summary(self, summary: dict) -> None:
        self._summary = summary  # the trackers get the last one when the run closes
        atomic_write_text(
            self.summary_path, json.dumps({k: json_value(v) for k, v in summary.items()}, indent=2) + "\n"
        )

    def read_summary(self) -> dict:
        if not self.summary_path.is_file():
            return {}
        try:
            return json.loads(self.summary_path.read_text())
        except json.JSONDecodeError:
            return {}
