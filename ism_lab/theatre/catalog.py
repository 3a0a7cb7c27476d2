"""The catalog: every policy that watched folders hold, described from their small files
only (config.yaml, summary.json, eval.json, sweep.json; never a torch file), so that a
sweep of 45 runs lists in a few tens of milliseconds (`ism-lab bench catalog`).

A watched path is one of:

* a run folder (it has config.yaml): one trained policy;
* a sweep output folder (it has sweep.json, `ism-lab reproduce`): every trial under
  runs/ and, under baselines/, each scripted baseline that was evaluated there;
* a folder of run folders (such as the dashboard's runs folder): each of them.

Anything else is refused with one message. A run that cannot be played yet (no policy.pt
and no checkpoint, a config.yaml that does not validate) is still listed, with
`problem` saying why, so the Runs tab can show it greyed out. The built-in scripted
policies (random, greedy) are always listed last.

"Train from here" (`copy_run_for_training`) copies a watched run into another runs
folder under a fresh name, so the trainer continues the copy and never the original.
"""

from __future__ import annotations

import copy
import json
import os
import shutil
import tempfile
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import yaml

from ism_lab.errors import UserError
from ism_lab.files import current_umask, finite_number, free_name
from ism_lab.methods import on_the_radio

if TYPE_CHECKING:
    from ism_lab.rl.runs import RunDir

SCRIPTED = ("random", "greedy")
KINDS = ("trained", "scripted")
SWEEP_FILE = "sweep.json"  # the sweep's driver writes it (ism_lab/sweep/driver.py)
EVAL_FILE = "eval.json"  # a sweep task's evaluation (ism_lab/sweep/trial.py)
_YAML_LOADER = getattr(yaml, "CSafeLoader", yaml.SafeLoader)  # the C parser: ~10x faster


@dataclass(frozen=True)
class PolicyEntry:
    """One policy the theatre can play, as the Runs tab lists it."""

    key: str  # stable id: "run:<folder>", "baseline:<folder>:<name>", "scripted:<name>"
    name: str  # the folder name (a baseline: "<name> (<folder>)"; built-in: the name)
    kind: str  # "trained" | "scripted"
    path: Path | None  # the run folder, the baselines folder, or None (built-in)
    source: Path | None  # the watched path it was found under
    sweep: str | None = None  # the sweep's name, when found in a sweep output folder
    layout: str | None = None  # None: any layout (a built-in scripted policy)
    mode: str | None = None  # None: any mode (scripted policies read only the local grid)
    encoder: str | None = None  # mlp | cnn
    network: str | None = None  # the trunk: "2x128"
    comm: dict = field(default_factory=dict)  # the network to the hub (drop, delay, offline, ...)
    occlusion: bool = False
    seed: int | None = None
    n_robots: int | None = None
    steps: int | None = None  # agent steps trained
    status: str | None = None  # the summary's: completed, running, stopped, ...
    final_avg_reward: float | None = None
    eval_score: float | None = None  # score per robot per episode in the evaluation (eval_note says which)
    eval_note: str = ""
    problem: str | None = None  # why it cannot be played, or None
    config: dict | None = field(default=None, compare=False, repr=False)  # the experiment, as read

    @property
    def playable(self) -> bool:
        return self.problem is None

    # the refusals, said the same wherever a policy is played or trained on
    def check_playable(self) -> None:
        if self.problem is not None:
            raise UserError(f"{self.name} cannot be played: {self.problem}")

    def check_trainable(self) -> Path:
        """The run folder to train further, or why there is none."""
        if self.kind != "trained" or self.path is None:
            raise UserError(f"{self.name} is a scripted policy: there is nothing to train")
        if self.problem is not None:
            raise UserError(f"{self.name} cannot be continued: {self.problem}")
        return self.path

    def row(self) -> dict:
        """The Runs tab's row: plain values (paths as text, no config)."""
        d = asdict(self)
        d.pop("config")
        d["path"] = str(self.path) if self.path else None
        d["source"] = str(self.source) if self.source else None
        d["playable"] = self.playable
        return d


# ----------------------------------------------------------------------------- small files


def _read_json(path: Path) -> dict:
    try:
        data = json.loads(path.read_text())
    except (OSError, ValueError):
        return {}
    return data if isinstance(data, dict) else {}


# config.yaml read before, by path: (size, mtime) when read -> what it gave. Parsing the
# YAML is most of a scan's time; a run's config.yaml is written once, so a rescan (the
# dashboard's) reads only the files that changed.
_CONFIGS: dict[str, tuple[tuple[int, int], tuple[dict | None, str | None]]] = {}


def _read_config(path: Path) -> tuple[dict | None, str | None]:
    """(the experiment as validated, None) or (None, why not)."""
    try:
        st = path.stat()
    except OSError as exc:
        return None, f"{path.name} cannot be read ({type(exc).__name__})"
    stamp, key = (st.st_size, st.st_mtime_ns), str(path.resolve())
    hit = _CONFIGS.get(key)
    if hit is not None and hit[0] == stamp:
        return hit[1]
    result = _parse_config(path)
    if len(_CONFIGS) > 10_000:
        _CONFIGS.clear()
    _CONFIGS[key] = (stamp, result)
    return result


def _parse_config(path: Path) -> tuple[dict | None, str | None]:
    from ism_lab.config import ExperimentConfig
    from pydantic import ValidationError

    try:
        raw = yaml.load(path.read_text(), Loader=_YAML_LOADER)
    except (OSError, yaml.YAMLError) as exc:
        return None, f"{path.name} cannot be read ({type(exc).__name__})"
    if not isinstance(raw, dict):
        return None, f"{path.name} is not a mapping of keys"
    try:
        return ExperimentConfig.model_validate(raw).model_dump(mode="json"), None
    except ValidationError as exc:
        first = exc.errors()[0]
        where = ".".join(str(p) for p in first["loc"]) or "(top level)"
        return None, f"{path.name} does not validate ({where}: {first['msg']})"


def _eval_score(record: dict, policy: str, n_robots: int | None, actions: str) -> tuple[float | None, str]:
    """Score per robot per episode of `policy` with the team's own size, from eval.json."""
    rows = [r for r in record.get("rows", []) if isinstance(r, dict) and r.get("policy") == policy]
    if not rows:
        return None, ""
    for wanted in (actions, "deterministic", "sampled", "scripted"):
        hit = [r for r in rows if r.get("actions") == wanted and r.get("n_robots") == n_robots]
        if hit:
            return finite_number(
                hit[0].get("episode_reward")
            ), f"score per robot per episode, {n_robots} robots, {wanted} actions, {hit[0].get('steps')} decisions"
    return None, f"evaluated, but not with {n_robots} robots"


def _has_policy(folder: Path) -> bool:
    if (folder / "policy.pt").is_file():
        return True
    ckpts = folder / "checkpoints"
    return ckpts.is_dir() and any(ckpts.glob("ckpt_*.pt"))


# ----------------------------------------------------------------------------- entries


def run_entry(folder: Path, source: Path, sweep: str | None = None, eval_actions: str = "deterministic") -> PolicyEntry:
    """The trained policy of one run folder, from its small files."""
    folder = Path(folder)
    cfg, problem = _read_config(folder / "config.yaml")
    cfg = copy.deepcopy(cfg)  # the entry's own: the cache's stays as read
    summary = _read_json(folder / "summary.json")
    if problem is None and not _has_policy(folder):
        problem = "no policy.pt and no checkpoint yet"
    base: dict[str, Any] = dict(
        key=f"run:{folder.resolve()}",
        name=folder.name,
        kind="trained",
        path=folder,
        source=source,
        sweep=sweep,
        status=summary.get("status"),
        steps=_int(summary.get("steps")),
        final_avg_reward=finite_number(summary.get("final_avg_reward")),
        problem=problem,
        config=cfg,
    )
    if cfg is None:
        return PolicyEntry(**base)
    ppo, world = cfg["ppo"], cfg["world"]
    n_robots = world["n_robots"]
    score, note = _eval_score(_read_json(folder / EVAL_FILE), "trained", n_robots, eval_actions)
    return PolicyEntry(
        **base,
        layout=Path(cfg["layout"]).stem if "/" in cfg["layout"] else cfg["layout"],
        mode=cfg["mode"],
        encoder=ppo["encoder"],
        network=f"{ppo['num_layers']}x{ppo['hidden_units']}",
        comm=cfg["comm"] if on_the_radio(cfg["mode"]) else {},
        occlusion=world["sensing"]["occlusion"],
        seed=cfg["seed"],
        n_robots=n_robots,
        eval_score=score,
        eval_note=note,
    )


def _int(value) -> int | None:
    v = finite_number(value)
    return int(v) if v is not None else None


def baseline_entries(folder: Path, source: Path, sweep: dict) -> list[PolicyEntry]:
    """The scripted policies a sweep evaluated in `folder` (baselines/<layout>_seed<s>/),
    one entry each, with the sweep's experiment for that layout."""
    record = _read_json(folder / EVAL_FILE)
    rows = [r for r in record.get("rows", []) if isinstance(r, dict)]
    names = [n for n in (record.get("spec") or {}).get("baselines", []) if n in SCRIPTED]
    if not rows or not names:
        return []
    layout = str(rows[0].get("layout", ""))
    cfg = dict(sweep.get("experiment") or {})
    if cfg:
        cfg = {**cfg, "layout": layout, "mode": "local"}
    n_robots = (cfg.get("world") or {}).get("n_robots")
    # the evaluation ran on seed offset + the sweep's seed: the entry names the sweep's
    offset = _int((((sweep.get("sweep") or {}).get("eval") or {}).get("seed_offset"))) or 0
    eval_seed = _int((record.get("spec") or {}).get("seed"))
    seed = eval_seed - offset if eval_seed is not None else None
    out = []
    for name in names:
        score, note = _eval_score(record, name, n_robots, "scripted")
        out.append(
            PolicyEntry(
                key=f"baseline:{folder.resolve()}:{name}",
                name=f"{name} ({folder.name})",
                kind="scripted",
                path=folder,
                source=source,
                sweep=sweep.get("name"),
                layout=Path(layout).stem if "/" in layout else layout,
                mode=None,
                occlusion=bool(((cfg.get("world") or {}).get("sensing") or {}).get("occlusion")),
                seed=seed,
                n_robots=n_robots,
                eval_score=score,
                eval_note=note,
                config=cfg or None,
            )
        )
    return out


def builtin_entries() -> list[PolicyEntry]:
    """random and greedy, to play on any world."""
    return [
        PolicyEntry(key=f"scripted:{name}", name=name, kind="scripted", path=None, source=None) for name in SCRIPTED
    ]


def sweep_entries(out: Path, source: Path) -> list[PolicyEntry]:
    sweep = _read_json(out / SWEEP_FILE)
    if not sweep:
        raise UserError(f"{out}/{SWEEP_FILE} cannot be read: is {out} a finished `ism-lab reproduce` output folder?")
    actions = ((sweep.get("sweep") or {}).get("report") or {}).get("actions", "deterministic")
    entries = [
        run_entry(d, source, sweep.get("name"), actions)
        for d in _subfolders(out / "runs")
        if (d / "config.yaml").is_file()
    ]
    for d in _subfolders(out / "baselines"):
        entries += baseline_entries(d, source, sweep)
    return entries


def _subfolders(folder: Path) -> list[Path]:
    try:
        return sorted(p for p in folder.iterdir() if p.is_dir() and not p.name.startswith("."))
    except OSError:
        return []


def scan_path(path: str | Path) -> list[PolicyEntry]:
    """Every policy one watched path holds; a path that is none of the three is refused."""
    path = Path(path).expanduser()
    if not path.exists():
        raise UserError(f"{path}: no such folder")
    if not path.is_dir():
        raise UserError(f"{path} is a file, not a run folder or a sweep output folder")
    if (path / SWEEP_FILE).is_file():
        return sweep_entries(path, path)
    if (path / "config.yaml").is_file():
        return [run_entry(path, path)]
    runs = [d for d in _subfolders(path) if (d / "config.yaml").is_file()]
    if runs:
        return [run_entry(d, path) for d in runs]
    raise UserError(
        f"{path} is neither a run folder (no config.yaml) nor a sweep output folder (no {SWEEP_FILE}), "
        "and holds no run folders"
    )


def scan(paths, *, builtins: bool = True) -> list[PolicyEntry]:
    """Every policy of the watched paths (each checked first: one bad path refuses the
    whole call, so a caller's list never changes half-way), then random and greedy."""
    found: dict[str, PolicyEntry] = {}
    for path in paths:
        for entry in scan_path(path):
            found.setdefault(entry.key, entry)  # a run watched twice is listed once
    out = list(found.values())
    return out + builtin_entries() if builtins else out


# ----------------------------------------------------------------------------- sorting and filtering

SORT_KEYS = ("name", "layout", "mode", "encoder", "seed", "steps", "final_avg_reward", "eval_score", "n_robots")


def sort_entries(entries: list[PolicyEntry], by: str = "name", descending: bool = False) -> list[PolicyEntry]:
    """Sorted by one column; entries without a value in it go last either way."""
    if by not in SORT_KEYS:
        raise UserError(f"cannot sort by {by!r}; use one of: {', '.join(SORT_KEYS)}")
    have = [e for e in entries if getattr(e, by) is not None]
    lack = [e for e in entries if getattr(e, by) is None]
    have.sort(key=lambda e: (getattr(e, by), e.name), reverse=descending)
    return have + sorted(lack, key=lambda e: e.name)


def filter_entries(
    entries: list[PolicyEntry],
    *,
    layout: str | None = None,
    mode: str | None = None,
    kind: str | None = None,
    playable: bool | None = None,
) -> list[PolicyEntry]:
    """Entries that match every filter given. A scripted policy plays in any mode and a
    built-in one on any layout, so those pass the mode and layout filters."""

    def keep(e: PolicyEntry) -> bool:
        return (
            (layout is None or e.layout in (None, layout))
            and (mode is None or e.mode in (None, mode))
            and (kind is None or e.kind == kind)
            and (playable is None or e.playable == playable)
        )

    return [e for e in entries if keep(e)]


def find(entries: list[PolicyEntry], key: str) -> PolicyEntry:
    for e in entries:
        if e.key == key:
            return e
    raise UserError(f"no policy {key!r} in the catalog (was its folder removed?)")


# ----------------------------------------------------------------------------- writing elsewhere


def ensure_outside(target: str | Path, watched) -> Path:
    """`target` resolved, if it lies outside every watched path; else one clear refusal.
    What the theatre writes (a copy to train, a recording, an export) goes through this."""
    t = Path(target).expanduser().resolve()
    for w in watched:
        if w is None:
            continue
        w = Path(w).expanduser().resolve()
        if t == w or w in t.parents:
            raise UserError(
                f"{target} lies inside the watched folder {w}; nothing is written into a watched "
                "folder: choose a place outside it (the dashboard's runs folder)"
            )
    return t


def fresh_run_name(root: Path, base: str) -> str:
    from ism_lab.rl.runs import check_run_name

    return free_name(root, check_run_name(f"{base}_continued"[:120]))


# a copy leaves out what describes the original run only: its sweep task's records and
# the evaluation of the original policy (the copy's policy will change)
_NOT_COPIED = {EVAL_FILE, "task.json", "error.txt"}
STARTED_FROM = "started_from_"  # checkpoints/started_from_ckpt_<steps>.pt: where a copy began


def copy_run_for_training(entry: PolicyEntry, runs_root: str | Path, watched=()) -> RunDir:
    """Copy a watched trained run into `runs_root` under a fresh name (`<name>_continued`,
    then -2, -3, ...) with its newest checkpoint (kept also as
    `checkpoints/started_from_<name>`, which no rotation deletes), ready for
    `Trainer(cfg, run, checkpoint=run.load_last_checkpoint())`. The original is only read.
    The copy appears whole or not at all (built in a hidden folder, then renamed).
    To train past the run's own `ppo.max_steps`, give the trainer a config with more."""
    from ism_lab.rl.runs import RunDir

    path = entry.check_trainable()
    root = ensure_outside(runs_root, [entry.source, path, *watched])
    original = RunDir.from_cli(str(path.resolve()))
    _, ckpt = original.load_last_checkpoint()  # refuses a run without one, or a corrupt one
    root.mkdir(parents=True, exist_ok=True)
    name = fresh_run_name(root, entry.name)
    tmp = Path(tempfile.mkdtemp(prefix=f".{name}.", suffix=".partial", dir=root))
    try:
        for src in sorted(original.path.iterdir()):
            if src.is_file() and src.name not in _NOT_COPIED and not src.name.startswith("."):
                shutil.copy2(src, tmp / src.name)
        (tmp / "checkpoints").mkdir()
        shutil.copy2(ckpt, tmp / "checkpoints" / ckpt.name)
        # and once more under a name the trainer's rotation of ckpt_*.pt never deletes:
        # the copy keeps the point it started from
        shutil.copy2(ckpt, tmp / "checkpoints" / f"{STARTED_FROM}{ckpt.name}")
        os.chmod(tmp, 0o777 & ~current_umask())
        os.rename(tmp, root / name)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    run = RunDir(name, root)
    run.log(
        f"copied from {path.resolve()} at {ckpt.name} to be trained further "
        f"({time.strftime('%Y-%m-%d %H:%M:%S')}); that checkpoint stays as checkpoints/{STARTED_FROM}{ckpt.name}"
    )
    return run
