"""Table I, Table II and the paper's claim, as rows of plain values computed from a
sweep's run folders (`ism_lab.report.data`): the paper's own statistics beside ones over
seeds that hold up (mean with a bootstrap interval, interquartile mean), each row with
the run folders it came from (`paths`)."""

from __future__ import annotations

import math

import numpy as np

from ism_lab.report.data import METHOD_NAMES, SweepData
from ism_lab.report.stats import NAN_ESTIMATE, Estimate, difference_ci, iqm_ci, mean_ci, percent_increase

TRAINED_ACTIONS = ("sampled", "deterministic")


def _conf(rcfg: dict) -> dict:
    return {"confidence": rcfg["confidence"]}


def _paper(paper: dict, *keys):
    node = paper
    for k in keys:
        if not isinstance(node, dict) or k not in node:
            return None
        node = node[k]
    return node


def _triple(values, prefix: str) -> dict:
    """A reference [mean, low, high] (over the slow world's 3 seeds) as the columns `ci()`
    reads (empty if there is none)."""
    if not values:
        return {}
    return {prefix: values[0], f"{prefix}_low": values[1], f"{prefix}_high": values[2], f"{prefix}_n": 3}


def table1(data: SweepData, paper: dict) -> list[dict]:
    rcfg = data.config["report"]
    rows = []
    for layout in data.layouts:
        for mode in data.modes:
            runs = [r for r in data.runs if r["layout"] == layout and r["method"] == mode]
            maxes = [r["max_avg_reward"] for r in runs]
            finals = [r["final_avg_reward"] for r in runs]
            ranked = [r for r in runs if math.isfinite(r["max_avg_reward"])]
            best = max(ranked, key=lambda r: r["max_avg_reward"]) if ranked else None
            rows.append(
                {
                    "layout": layout,
                    "method": mode,
                    "method_name": METHOD_NAMES[mode],
                    "n_seeds": len(runs),
                    # the paper's statistic: the highest window of the best of all runs
                    "max_avg_reward": best["max_avg_reward"] if best else math.nan,
                    "max_seed": best["seed"] if best else None,
                    "max_path": best["path"] if best else None,
                    **mean_ci(maxes, **_conf(rcfg)).as_dict("max_avg_reward_mean"),
                    **mean_ci(finals, **_conf(rcfg)).as_dict("final_avg_reward_mean"),
                    **iqm_ci(finals, **_conf(rcfg), n_boot=rcfg["bootstrap_samples"]).as_dict("final_avg_reward_iqm"),
                    "paper_max_avg_reward": _paper(paper, "table1", layout, mode),
                    "slow_world_max_avg_reward": _paper(paper, "slow_world", "table1", layout, mode, "max"),
                    **_triple(
                        _paper(paper, "slow_world", "table1", layout, mode, "final"), "slow_world_final_avg_reward"
                    ),
                    "paths": ";".join(r["path"] for r in runs),
                }
            )
    return rows


def _best_seed(data: SweepData, layout: str, mode: str) -> int | None:
    runs = [
        r for r in data.runs if r["layout"] == layout and r["method"] == mode and math.isfinite(r["max_avg_reward"])
    ]
    return max(runs, key=lambda r: r["max_avg_reward"])["seed"] if runs else None


def table2(data: SweepData, paper: dict) -> list[dict]:
    rcfg = data.config["report"]
    robots = data.config["eval"]["robots"]
    rows = []
    for n in robots:
        for layout in data.layouts:
            here = [e for e in data.evals if e["n_robots"] == n and e["layout"] == layout]
            for actions in TRAINED_ACTIONS:
                local = [e for e in here if e["method"] == "local" and e["actions"] == actions]
                local_scores = [e["team_score_per_episode"] for e in local]
                local_best = _best_seed(data, layout, "local")
                local_best_score = next(
                    (e["team_score_per_episode"] for e in local if e["seed"] == local_best), math.nan
                )
                for method in data.methods:
                    trained = method in data.modes
                    if not trained and actions != rcfg["actions"]:
                        continue  # a baseline once, beside the actions the report shows
                    sel = [
                        e
                        for e in here
                        if e["method"] == method and e["actions"] == (actions if trained else "scripted")
                    ]
                    if trained and not sel:
                        continue  # e.g. no sampled evaluation in this sweep
                    scores = [e["team_score_per_episode"] for e in sel]
                    row = {
                        "n_robots": n,
                        "layout": layout,
                        "method": method,
                        "method_name": METHOD_NAMES[method],
                        "actions": actions if trained else "scripted",
                        "n_seeds": len(sel),
                    }
                    for key in (
                        "packages_per_episode",
                        "trash_per_episode",
                        "team_score_per_episode",
                        "score_per_robot_per_episode",
                    ):
                        row.update(mean_ci([e[key] for e in sel], **_conf(rcfg)).as_dict(key))
                    inc = (
                        difference_ci(scores, local_scores, relative=True, **_conf(rcfg))
                        if method != "local"
                        else NAN_ESTIMATE
                    )
                    row.update(inc.as_dict("inc_pct_vs_local"))
                    best = _best_seed(data, layout, method) if trained else None
                    best_score = next((e["team_score_per_episode"] for e in sel if e["seed"] == best), math.nan)
                    row.update(
                        {
                            "best_seed": best,
                            "best_seed_team_score_per_episode": best_score,
                            "best_seed_inc_pct_vs_local": percent_increase(best_score, local_best_score)
                            if method != "local"
                            else math.nan,
                        }
                    )
                    p = _paper(paper, "table2", n, layout, method) or [None, None, None]
                    row.update(
                        {
                            "paper_packages": p[0],
                            "paper_trash": p[1],
                            "paper_inc_pct": p[2],
                            "paper_score_per_robot": _paper(paper, "fig4_per_robot", n, layout, method),
                            **_triple(
                                _paper(paper, "slow_world", "table2_team_score", n, layout, method),
                                "slow_world_team_score",
                            ),
                            "paths": ";".join(e["path"] for e in sel),
                        }
                    )
                    rows.append(row)
    return rows


def coverage_table(data: SweepData) -> list[dict]:
    """Per layout and method: the share of the packages and trash on the floor that at
    least one robot of the team observes (what ISM-Shared holds of ISM-Global's items),
    from the trained policies' evaluations, mean over seeds. Empty for sweeps evaluated
    before the evaluation measured it."""
    rcfg = data.config["report"]
    rows = []
    for layout, mode, robots, sel in _training_team_evals(data, "coverage_packages"):
        rows.append(
            {
                "layout": layout,
                "method": mode,
                "method_name": METHOD_NAMES[mode],
                "n_robots": robots,
                **mean_ci([e["coverage_packages"] * 100 for e in sel], **_conf(rcfg)).as_dict("coverage_packages_pct"),
                **mean_ci([e["coverage_trash"] * 100 for e in sel], **_conf(rcfg)).as_dict("coverage_trash_pct"),
            }
        )
    return rows


def radio_table(data: SweepData) -> list[dict]:
    """Per layout and method: what the robots put on the radio, bytes per robot per
    decision (`ism_lab/ism/bandwidth.py`), measured in the trained policies' evaluation
    with the training team size, mean over seeds. Empty for sweeps evaluated before the
    evaluation measured it."""
    rows = []
    for layout, mode, robots, sel in _training_team_evals(data, "upload_bytes"):
        rows.append(
            {
                "layout": layout,
                "method": mode,
                "method_name": METHOD_NAMES[mode],
                "n_robots": robots,
                "upload_bytes": float(np.mean([e["upload_bytes"] for e in sel])),
                "broadcast_bytes": float(np.mean([e["broadcast_bytes"] for e in sel])),
                "n_seeds": len(sel),
            }
        )
    return rows


def _training_team_evals(data: SweepData, measured: str):
    """(layout, method, team size, evaluations) for each layout and method whose trained
    policies' evaluations with the training team size (4, or the first evaluated) have
    the key `measured` (sweeps evaluated before it was measured have none)."""
    actions = data.config["report"]["actions"]
    robots = 4 if 4 in data.config["eval"]["robots"] else data.config["eval"]["robots"][0]
    for layout in data.layouts:
        for mode in data.modes:
            sel = [
                e
                for e in data.evals
                if e["layout"] == layout
                and e["method"] == mode
                and e["n_robots"] == robots
                and e["actions"] == actions
                and e.get(measured) is not None
            ]
            if sel:
                yield layout, mode, robots, sel


def _verdict(est: Estimate, what: str) -> str:
    if est.n == 0 or not math.isfinite(est.value):
        return "no data"
    if est.n < 2:
        return "one seed: no interval"
    if est.low > 0:
        return f"{what} higher"
    if est.high < 0:
        return f"{what} lower"
    return "not resolved"


def claims(data: SweepData, t2: list[dict]) -> list[dict]:
    """The paper's claim, checked: ISM-Global and ISM-Shared above Local-MARL in every
    layout (final training reward) and with every team size (evaluation team score)."""
    rcfg = data.config["report"]
    out: list[dict] = []
    if "local" not in data.modes:
        return out
    for layout in data.layouts:
        local = [r["final_avg_reward"] for r in data.runs if r["layout"] == layout and r["method"] == "local"]
        for mode in data.modes:
            if mode == "local":
                continue
            mine = [r["final_avg_reward"] for r in data.runs if r["layout"] == layout and r["method"] == mode]
            est = difference_ci(mine, local, **_conf(rcfg))
            out.append(
                {
                    "claim": "training",
                    "layout": layout,
                    "method": mode,
                    "n_robots": None,
                    "measure": "final avg reward minus Local's",
                    **est.as_dict("difference"),
                    "n_seeds_method": len(mine),
                    "n_seeds_local": len(local),
                    "verdict": _verdict(est, METHOD_NAMES[mode]),
                }
            )
    actions = rcfg["actions"]
    for row in t2:
        if row["method"] == "local" or row["method"] not in data.modes or row["actions"] != actions:
            continue
        n, layout, mode = row["n_robots"], row["layout"], row["method"]

        def scores(method, n=n, layout=layout):
            return [
                e["team_score_per_episode"]
                for e in data.evals
                if e["n_robots"] == n and e["layout"] == layout and e["method"] == method and e["actions"] == actions
            ]

        # the verdict from the difference of team scores, always defined; the % beside it
        # (the paper's unit) only when Local's score is positive
        est = difference_ci(scores(mode), scores("local"), **_conf(rcfg))
        out.append(
            {
                "claim": "transfer" if n != 4 else "evaluation",
                "layout": layout,
                "method": mode,
                "n_robots": n,
                "measure": "team score per episode minus Local's",
                **est.as_dict("difference"),
                "inc_pct": row["inc_pct_vs_local"],
                "inc_pct_low": row["inc_pct_vs_local_low"],
                "inc_pct_high": row["inc_pct_vs_local_high"],
                "inc_pct_n": row["inc_pct_vs_local_n"],
                "n_seeds_method": row["n_seeds"],
                "n_seeds_local": len(scores("local")),
                "verdict": _verdict(est, METHOD_NAMES[mode]),
            }
        )
    return out
