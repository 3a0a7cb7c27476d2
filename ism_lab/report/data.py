"""Numbers of a sweep's output folder, read back from its run folders (never from
anything the driver remembered): one row per trained run, one row per evaluation, the
training curves, and the paper's own numbers for comparison.

Units. Training: "average reward" is the trainer's avg_reward column (SPEC 7: mean
undiscounted robot-episode reward of a summary window). Evaluation: counts are divided
by the number of episodes the evaluation spans (team decision steps / episode length),
so they read "per episode of the whole team", like the paper's Table II; score per robot
is that team score / robots, the unit of the training curve.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

from ism_lab.config import STATIC_CONFIGS
from ism_lab.files import read_yaml
from ism_lab.methods import METHODS
from ism_lab.rl.runs import RunDir
from ism_lab.sweep.driver import TASK_FILE
from ism_lab.sweep.plan import baseline_name, trial_name
from ism_lab.sweep.trial import EVAL_FILE, read_json

PAPER_NUMBERS = STATIC_CONFIGS / "reference" / "ism_marl_paper.yaml"
SLOW_WORLD_NUMBERS = STATIC_CONFIGS / "reference" / "slow_robots_results.yaml"
METHOD_NAMES = {**{m.name: m.label for m in METHODS.values()}, "random": "random", "greedy": "greedy"}


def training_numbers(rows: list[dict], final_windows: int) -> dict:
    """Max and final average reward of one run's metrics rows. Only windows in which
    episodes ended carry an average reward (all worlds end their episodes together)."""
    pts = [(int(r["steps"]), r["avg_reward"]) for r in rows if math.isfinite(r.get("avg_reward", math.nan))]
    if not pts:
        return {
            "max_avg_reward": math.nan,
            "max_at_step": None,
            "final_avg_reward": math.nan,
            "final_windows_used": 0,
            "reward_windows": 0,
        }
    best = max(pts, key=lambda p: p[1])
    tail = [p[1] for p in pts[-final_windows:]]
    return {
        "max_avg_reward": best[1],
        "max_at_step": best[0],
        "final_avg_reward": sum(tail) / len(tail),
        "final_windows_used": len(tail),
        "reward_windows": len(pts),
    }


@dataclass
class SweepData:
    out: Path
    sweep: dict  # sweep.json
    runs: list[dict] = field(default_factory=list)
    evals: list[dict] = field(default_factory=list)
    conditions: list[dict] = field(default_factory=list)  # evaluations under other settings
    # the same evaluation of the trials' checkpoints (eval.checkpoints); "at": the steps asked for
    checkpoint_evals: list[dict] = field(default_factory=list)
    curves: dict = field(default_factory=dict)  # (layout, mode) -> {seed: [(steps, avg_reward)]}
    missing: list[str] = field(default_factory=list)

    @property
    def config(self) -> dict:
        return self.sweep["sweep"]

    @property
    def layouts(self) -> list[str]:
        return [Path(x).stem for x in self.config["layouts"]]

    @property
    def modes(self) -> list[str]:
        return list(self.config["modes"])

    @property
    def methods(self) -> list[str]:
        return self.modes + list(self.config["eval"]["baselines"])


def _eval_rows(record: dict, base: dict, path: str) -> list[dict]:
    length = record.get("episode_length")
    rows = []
    for r in record.get("rows", []):
        episodes = r["steps"] / length
        method = base["method"] if r["policy"] == "trained" else r["policy"]
        rows.append(
            {
                **base,
                "method": method,
                "actions": r["actions"],
                "n_robots": r["n_robots"],
                "eval_steps": r["steps"],
                "episodes": episodes,
                "eval_seed": record["spec"]["seed"],
                "packages": r["packages"],
                "trash": r["trash"],
                "team_score": r["team_score"],
                "robots_shot": r["robots_shot"],
                "trash_touched": r["trash_touched"],
                "packages_per_episode": r["packages"] / episodes,
                "trash_per_episode": r["trash"] / episodes,
                "team_score_per_episode": r["team_score"] / episodes,
                "score_per_robot_per_episode": r["episode_reward"],
                "coverage_packages": r.get("coverage_packages"),
                "coverage_trash": r.get("coverage_trash"),
                "upload_bytes": r.get("upload_bytes_per_robot_decision"),
                "broadcast_bytes": r.get("broadcast_bytes_per_robot_decision"),
                "path": path,
            }
        )
    return rows


def load(out: Path) -> SweepData:
    from ism_lab.errors import UserError

    out = Path(out)
    sweep = read_json(out / "sweep.json")
    if not sweep:
        raise UserError(f"{out} holds no sweep (no sweep.json): run `ism-lab reproduce --out {out}` first")
    data = SweepData(out, sweep)
    cfg = sweep["sweep"]
    max_steps = sweep["max_steps"]
    final_windows = cfg["report"]["final_windows"]
    for layout in cfg["layouts"]:
        stem = Path(layout).stem
        for mode in cfg["modes"]:
            for seed in sweep["seeds_list"]:
                name = trial_name(stem, mode, seed)
                run = RunDir(name, out / "runs")
                rel = run.path.relative_to(out).as_posix()
                summary = run.read_summary()
                completed = summary.get("status") == "completed" and (summary.get("steps") or 0) >= max_steps
                record = read_json(run.path / EVAL_FILE)
                evaluated = completed and record.get("policy_steps") == summary.get("steps")
                if not evaluated:
                    data.missing.append(name)
                if not completed:
                    continue
                rows = run.read_metrics()
                task = read_json(run.path / TASK_FILE)
                data.runs.append(
                    {
                        "layout": stem,
                        "method": mode,
                        "seed": seed,
                        "path": rel,
                        "steps": summary["steps"],
                        "wall_time_s": summary.get("wall_time"),
                        "steps_per_s": summary.get("steps_per_s"),
                        "host": task.get("host"),
                        **training_numbers(rows, final_windows),
                    }
                )
                data.curves.setdefault((stem, mode), {})[seed] = [
                    (int(r["steps"]), r["avg_reward"]) for r in rows if math.isfinite(r["avg_reward"])
                ]
                if evaluated:
                    data.evals += _eval_rows(
                        record, {"layout": stem, "method": mode, "seed": seed, "source": "trained"}, rel
                    )
                    for c in record.get("checkpoints", []):
                        data.checkpoint_evals += [
                            {**row, "at": c["wanted"], "policy_steps": c["policy_steps"]}
                            for row in _eval_rows(
                                {**record, "rows": c["rows"]},
                                {"layout": stem, "method": mode, "seed": seed, "source": "trained"},
                                rel,
                            )
                        ]
                    data.conditions += [
                        {**row, "condition": c["condition"], "set": c["set"]}
                        for c, row in zip(
                            record.get("conditions", []),
                            _eval_rows(
                                {**record, "rows": record.get("conditions", [])},
                                {"layout": stem, "method": mode, "seed": seed, "source": "trained"},
                                rel,
                            ),
                        )
                    ]
        for seed in sweep["seeds_list"]:
            if not cfg["eval"]["baselines"]:
                break
            folder = out / "baselines" / baseline_name(stem, seed)
            record = read_json(folder / EVAL_FILE)
            if not record:
                data.missing.append(f"baselines/{folder.name}")
                continue
            data.evals += _eval_rows(
                record,
                {"layout": stem, "method": None, "seed": seed, "source": "scripted"},
                folder.relative_to(out).as_posix(),
            )
    return data


def paper_numbers() -> dict:
    """The paper's numbers, and under "slow_world" this lab's earlier results in the
    slow-robot world (robots capped at 5 units/s), to print beside a sweep's."""
    paper = read_yaml(PAPER_NUMBERS)
    paper["slow_world"] = read_yaml(SLOW_WORLD_NUMBERS)
    return paper
