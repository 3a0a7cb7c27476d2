"""REPORT.md of a sweep's output folder: Table I and Table II as the paper reports them,
beside statistics over seeds that hold up (mean with a 95% bootstrap interval,
interquartile mean), the figures, and CSV / JSON of every number with the run folder
it came from.

    OUT/REPORT.md
    OUT/results.json                 everything below, plus the sweep and its invocations
    OUT/tables/runs.csv              one row per trained run (path column: its folder)
    OUT/tables/evaluations.csv       one row per (policy, team size, actions, seed)
    OUT/tables/table1.csv            per layout x method
    OUT/tables/table2.csv            per team size x layout x method x actions
    OUT/tables/claims.csv            ISM vs Local, training and transfer, with verdicts
    OUT/figures/fig3_training_curves.png, fig4_score_per_robot.png

Everything is recomputed from the run folders on every call, so the report of a rerun,
or of a sweep still running (`ism-lab reproduce --report-only`), is always current.
"""

from __future__ import annotations

import csv
import io
import json
import math
from pathlib import Path

from ism_lab.sweep.progress import fmt_duration
from ism_lab.report_data import METHOD_NAMES, SweepData, load, paper_numbers
from ism_lab.runs import atomic_write_text
from ism_lab.stats import NAN_ESTIMATE, Estimate, bootstrap_ci, difference_ci, iqm_ci, percent_increase

TRAINED_ACTIONS = ("sampled", "deterministic")


# ----------------------------------------------------------------------------- tables

def _boot(rcfg: dict) -> dict:
    return {"confidence": rcfg["confidence"], "n_boot": rcfg["bootstrap_samples"]}


def _paper(paper: dict, *keys):
    node = paper
    for k in keys:
        if not isinstance(node, dict) or k not in node:
            return None
        node = node[k]
    return node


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
            rows.append({
                "layout": layout, "method": mode, "method_name": METHOD_NAMES[mode], "n_seeds": len(runs),
                # the paper's statistic: the highest window of the best of all runs
                "max_avg_reward": best["max_avg_reward"] if best else math.nan,
                "max_seed": best["seed"] if best else None, "max_path": best["path"] if best else None,
                **bootstrap_ci(maxes, **_boot(rcfg)).as_dict("max_avg_reward_mean"),
                **bootstrap_ci(finals, **_boot(rcfg)).as_dict("final_avg_reward_mean"),
                **iqm_ci(finals, **_boot(rcfg)).as_dict("final_avg_reward_iqm"),
                "paper_max_avg_reward": _paper(paper, "table1", layout, mode),
                "paths": ";".join(r["path"] for r in runs)})
    return rows


def _best_seed(data: SweepData, layout: str, mode: str) -> int | None:
    runs = [r for r in data.runs if r["layout"] == layout and r["method"] == mode
            and math.isfinite(r["max_avg_reward"])]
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
                local_best_score = next((e["team_score_per_episode"] for e in local if e["seed"] == local_best),
                                        math.nan)
                for method in data.methods:
                    trained = method in data.modes
                    if not trained and actions != rcfg["actions"]:
                        continue  # a baseline once, beside the actions the report shows
                    sel = [e for e in here if e["method"] == method
                           and e["actions"] == (actions if trained else "scripted")]
                    if trained and not sel:
                        continue  # e.g. no sampled evaluation in this sweep
                    scores = [e["team_score_per_episode"] for e in sel]
                    row = {"n_robots": n, "layout": layout, "method": method, "method_name": METHOD_NAMES[method],
                           "actions": actions if trained else "scripted", "n_seeds": len(sel)}
                    for key in ("packages_per_episode", "trash_per_episode", "team_score_per_episode",
                                "score_per_robot_per_episode"):
                        row.update(bootstrap_ci([e[key] for e in sel], **_boot(rcfg)).as_dict(key))
                    inc = (difference_ci(scores, local_scores, relative=True, **_boot(rcfg))
                           if method != "local" else NAN_ESTIMATE)
                    row.update(inc.as_dict("inc_pct_vs_local"))
                    best = _best_seed(data, layout, method) if trained else None
                    best_score = next((e["team_score_per_episode"] for e in sel if e["seed"] == best), math.nan)
                    row.update({"best_seed": best, "best_seed_team_score_per_episode": best_score,
                                "best_seed_inc_pct_vs_local": percent_increase(best_score, local_best_score)
                                if method != "local" else math.nan})
                    p = _paper(paper, "table2", n, layout, method) or [None, None, None]
                    row.update({"paper_packages": p[0], "paper_trash": p[1], "paper_inc_pct": p[2],
                                "paper_score_per_robot": _paper(paper, "fig4_per_robot", n, layout, method),
                                "paths": ";".join(e["path"] for e in sel)})
                    rows.append(row)
    return rows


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
    out = []
    if "local" not in data.modes:
        return out
    for layout in data.layouts:
        local = [r["final_avg_reward"] for r in data.runs if r["layout"] == layout and r["method"] == "local"]
        for mode in data.modes:
            if mode == "local":
                continue
            mine = [r["final_avg_reward"] for r in data.runs if r["layout"] == layout and r["method"] == mode]
            est = difference_ci(mine, local, **_boot(rcfg))
            out.append({"claim": "training", "layout": layout, "method": mode, "n_robots": None,
                        "measure": "final avg reward minus Local's", **est.as_dict("difference"),
                        "n_seeds_method": len(mine), "n_seeds_local": len(local),
                        "verdict": _verdict(est, METHOD_NAMES[mode])})
    actions = rcfg["actions"]
    for row in t2:
        if row["method"] == "local" or row["method"] not in data.modes or row["actions"] != actions:
            continue
        n, layout, mode = row["n_robots"], row["layout"], row["method"]

        def scores(method):
            return [e["team_score_per_episode"] for e in data.evals if e["n_robots"] == n
                    and e["layout"] == layout and e["method"] == method and e["actions"] == actions]

        # the verdict from the difference of team scores, always defined; the % beside it
        # (the paper's unit) only when Local's score is positive
        est = difference_ci(scores(mode), scores("local"), **_boot(rcfg))
        out.append({"claim": "transfer" if n != 4 else "evaluation", "layout": layout, "method": mode,
                    "n_robots": n, "measure": "team score per episode minus Local's", **est.as_dict("difference"),
                    "inc_pct": row["inc_pct_vs_local"], "inc_pct_low": row["inc_pct_vs_local_low"],
                    "inc_pct_high": row["inc_pct_vs_local_high"], "inc_pct_n": row["inc_pct_vs_local_n"],
                    "n_seeds_method": row["n_seeds"], "n_seeds_local": len(scores("local")),
                    "verdict": _verdict(est, METHOD_NAMES[mode])})
    return out


# ----------------------------------------------------------------------------- files

def _clean(value):
    """A CSV / JSON value: NaN and Inf are missing (empty cell, null), numpy scalars plain."""
    if hasattr(value, "item"):
        value = value.item()
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value


def _csv(rows: list[dict]) -> str:
    buf = io.StringIO()
    if rows:
        cols = list(dict.fromkeys(k for r in rows for k in r))
        w = csv.DictWriter(buf, fieldnames=cols)
        w.writeheader()
        for r in rows:
            w.writerow({k: "" if _clean(r.get(k)) is None else _clean(r.get(k)) for k in cols})
    return buf.getvalue()


def _json_clean(obj):
    if isinstance(obj, dict):
        return {str(k): _json_clean(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_json_clean(v) for v in obj]
    return _clean(obj)


def f(x, nd: int = 1) -> str:
    if x is None or (isinstance(x, float) and not math.isfinite(x)):
        return "—"
    return f"{x:.{nd}f}"


def ci(row: dict, key: str, nd: int = 1) -> str:
    v, lo, hi, n = row.get(key), row.get(f"{key}_low"), row.get(f"{key}_high"), row.get(f"{key}_n")
    if v is None or not math.isfinite(v):
        return "—"
    if not n or n < 2:
        return f(v, nd)
    if lo is None or not math.isfinite(lo):
        return f"{f(v, nd)} [no finite interval]"
    return f"{f(v, nd)} [{f(lo, nd)}, {f(hi, nd)}]"


# ----------------------------------------------------------------------------- REPORT.md

def _what_was_run(data: SweepData) -> list[str]:
    s, cfg = data.sweep, data.config
    exp = s["experiment"]
    invocations = s.get("invocations", [])
    # the machine of the last invocation that ran something (a rerun that only rebuilt
    # the report may have been elsewhere)
    ran = [i for i in invocations if any(v for k, v in i.get("planned", {}).items() if k != "skip")]
    last = (ran or invocations or [{}])[-1]
    m = last.get("machine", {})
    trials = len(cfg["layouts"]) * len(cfg["modes"]) * len(s["seeds_list"])
    train_s = [r["wall_time_s"] for r in data.runs if r.get("wall_time_s")]
    rates = [r["steps_per_s"] for r in data.runs if r.get("steps_per_s")]
    wall = sum(i.get("wall_s") or 0 for i in invocations)
    e = cfg["eval"]
    clusters = sorted({(i.get("cluster") or {}).get("where", "") for i in invocations} - {""})
    hosts = sorted({r["host"] for r in data.runs if r.get("host")})
    lines = [
        "## What was run", "",
        f"- Sweep config: `{s['config_file']}` (name `{cfg['name']}`), base experiment `{s['experiment_file']}`"
        f" with overrides `{json.dumps(cfg['overrides'])}`; the full resolved experiment is in `sweep.json`.",
        f"- Layouts {', '.join(data.layouts)}; modes {', '.join(METHOD_NAMES[x] for x in data.modes)}; "
        f"seeds {', '.join(map(str, s['seeds_list']))}: {trials} trials, {len(data.runs)} trained to the end"
        + (f"; not finished: {', '.join(data.missing)}" if data.missing else "") + ".",
        f"- Training: {exp['world']['n_robots']} robots, {s['max_steps']:,} agent steps (robot decisions) per "
        f"trial, episodes of {exp['world']['episode_length']} decisions, PPO buffer {exp['ppo']['buffer_size']}, "
        f"batch {exp['ppo']['batch_size']}, lr {exp['ppo']['learning_rate']} (linear decay), "
        f"{exp['ppo']['num_layers']} x {exp['ppo']['hidden_units']} hidden, summary window "
        f"{exp['ppo']['summary_freq']:,} steps.",
        f"- Evaluation: teams of {', '.join(map(str, e['robots']))} robots, {e['steps']:,} team decision steps each "
        f"over {e['n_envs']} worlds ({e['steps'] / exp['world']['episode_length']:g} episodes), trained policies "
        f"with {'deterministic and sampled' if e['sampled'] else 'deterministic'} actions, baselines "
        f"{', '.join(e['baselines']) or 'none'} once per layout and seed (they read only the local grid, so the "
        f"mode does not matter to them) on the same worlds (seed {e['seed_offset']} + s).",
        f"- Wall time: {fmt_duration(wall)} over {len(invocations)} invocation(s); training took "
        f"{fmt_duration(sum(train_s))} of task time in all, {fmt_duration(sum(train_s) / max(len(train_s), 1))} and "
        f"{sum(rates) / max(len(rates), 1):,.0f} agent steps/s per trial on average.",
        f"- Machine (last invocation that ran tasks): {m.get('host', '?')}, {m.get('cpu', '?')}, {m.get('cpu_count', '?')} cores, "
        f"{m.get('memory_gib', '?')} GiB; Python {m.get('python', '?')}, torch {m.get('torch', '?')}, "
        f"ray {m.get('ray', '?')}, numpy {m.get('numpy', '?')}; git {str(m.get('git_commit'))[:12]}"
        f"{' (with uncommitted changes)' if m.get('git_dirty') else ''}."
        + (f" Ran on: {'; '.join(clusters)}" if clusters else "")
        + (f" (nodes {', '.join(hosts)})." if hosts else ""),
        "",
    ]
    return lines


def _claims_md(data: SweepData, cl: list[dict]) -> list[str]:
    n = len(data.sweep["seeds_list"])
    lines = ["## The claim, checked", "",
             "The paper: ISM-Global and ISM-Shared beat Local-MARL in all three scenes and transfer to unseen "
             "team sizes. Below, each comparison with a 95% bootstrap interval over seeds (seeds of the two "
             "methods resampled independently); *higher* / *lower* only when the interval excludes zero.", ""]
    if not cl:
        return lines + ["(no Local-MARL runs in this sweep: nothing to compare with)", ""]
    for kind, title in (("training", "Training (final average reward, method minus Local)"),
                        ("evaluation", "Evaluation with the training team size (team score per episode, "
                                       "method minus Local)"),
                        ("transfer", "Transfer to unseen team sizes (team score per episode, method minus Local)")):
        rows = [c for c in cl if c["claim"] == kind]
        if not rows:
            continue
        won = sum("higher" in c["verdict"] for c in rows)
        lost = sum("lower" in c["verdict"] for c in rows)
        lines += [f"**{title}**: higher in {won}, lower in {lost}, not resolved in {len(rows) - won - lost} of "
                  f"{len(rows)} comparisons.", "",
                  "| layout | method | robots | difference [95% CI] | inc % vs Local [95% CI] | verdict |",
                  "| --- | --- | --- | --- | --- | --- |"]
        for c in rows:
            lines.append(f"| {c['layout']} | {METHOD_NAMES[c['method']]} | {c['n_robots'] or ''} | "
                         f"{ci(c, 'difference')} | {ci(c, 'inc_pct') if 'inc_pct' in c else ''} | {c['verdict']} |")
        lines.append("")
    lines += [f"With {n} seed(s) per method a percentile bootstrap interval is optimistic (it cannot show "
              "variation the seeds did not); treat *not resolved* as the honest answer when seeds are few.", ""]
    return lines


def _table1_md(t1: list[dict]) -> list[str]:
    lines = ["## Table I: average reward during training (4 robots)", "",
             "*Max* is the paper's statistic: the highest summary window of the best run (a maximum over "
             "seeds and windows, biased upwards, more so with more seeds). Beside it: each run's final average "
             "reward (mean of its last windows with ended episodes) as the mean over seeds with a 95% bootstrap "
             "interval, and the interquartile mean (IQM) over seeds (Agarwal et al. 2021) with its interval.", "",
             "| layout | method | max (paper's statistic) | paper | mean of per-run max | final, mean [95% CI] "
             "| final, IQM [95% CI] | seeds |",
             "| --- | --- | --- | --- | --- | --- | --- | --- |"]
    for r in t1:
        lines.append(f"| {r['layout']} | {r['method_name']} | {f(r['max_avg_reward'])} "
                     f"| {f(r['paper_max_avg_reward'], 0)} | {ci(r, 'max_avg_reward_mean')} "
                     f"| {ci(r, 'final_avg_reward_mean')} | {ci(r, 'final_avg_reward_iqm')} | {r['n_seeds']} |")
    return lines + [""]


def _table2_md(t2: list[dict], actions: str) -> list[str]:
    lines = [f"## Table II: evaluation with 3, 4 and 5 robots (trained with 4; {actions} actions)", "",
             "Per episode of the whole team (evaluation totals / episodes), mean over seeds [95% CI]. *inc* is "
             "the % increase of the mean team score over Local-MARL's, with a bootstrap interval. *Best seed* "
             "is what the paper shows: the policy of the run with the highest training maximum.", "",
             "| robots | layout | method | packages | trash | team score [95% CI] | inc % vs Local [95% CI] "
             "| best seed: score (inc %) | paper: packages, trash, inc % |",
             "| --- | --- | --- | --- | --- | --- | --- | --- | --- |"]
    for r in t2:
        if r["actions"] not in (actions, "scripted"):
            continue
        best = (f"{f(r['best_seed_team_score_per_episode'])} ({f(r['best_seed_inc_pct_vs_local'])})"
                if r["best_seed"] is not None else "")
        paper = (f"{f(r['paper_packages'], 2)}, {f(r['paper_trash'], 2)}, {f(r['paper_inc_pct'], 2)}"
                 if r["paper_packages"] is not None else "")
        lines.append(f"| {r['n_robots']} | {r['layout']} | {r['method_name']} | {ci(r, 'packages_per_episode')} "
                     f"| {ci(r, 'trash_per_episode')} | {ci(r, 'team_score_per_episode')} "
                     f"| {ci(r, 'inc_pct_vs_local')} | {best} | {paper} |")
    return lines + ["", "The paper's Table II has no 4-robot rows; its text gives 4-robot scores per robot "
                    "(Fig. 4), drawn in the figure below. `tables/table2.csv` also holds the other action kind.", ""]


def render(data: SweepData, t1, t2, cl, paper: dict) -> str:
    lines = [f"# ISM-MARL reproduction: `{data.config['name']}`", "",
             "Generated by `ism-lab reproduce` from the run folders in this directory; every number is in "
             "`results.json` and `tables/*.csv`, each row with the run folder it came from (`path`).", ""]
    lines += _what_was_run(data)
    lines += _claims_md(data, cl)
    lines += _table1_md(t1)
    lines += _table2_md(t2, data.config["report"]["actions"])
    lines += ["## Figures", "",
              "Fig. 3 (training curves; mean over seeds with a pointwise 95% bootstrap band; dashed: the "
              "baselines' 4-robot score per robot-episode):", "", "![Fig. 3](figures/fig3_training_curves.png)", "",
              "Fig. 4 (average score per robot and episode by team size, mean over seeds with 95% intervals; "
              "x: the paper's 4-robot values):", "", "![Fig. 4](figures/fig4_score_per_robot.png)", "",
              "## Notes on the paper's numbers", ""]
    lines += [f"- {note}" for note in paper.get("notes", [])]
    return "\n".join(lines) + "\n"


def write_report(out: Path) -> Path:
    """Recompute every table and figure from the run folders in `out`; returns REPORT.md."""
    from ism_lab.report_figures import fig3_training_curves, fig4_score_per_robot

    out = Path(out)
    data = load(out)
    paper = paper_numbers()
    t1, t2 = table1(data, paper), table2(data, paper)
    cl = claims(data, t2)
    tables = out / "tables"
    tables.mkdir(parents=True, exist_ok=True)
    for name, rows in (("runs", data.runs), ("evaluations", data.evals), ("table1", t1), ("table2", t2),
                       ("claims", cl)):
        atomic_write_text(tables / f"{name}.csv", _csv(rows))
    fig3_training_curves(data, out / "figures" / "fig3_training_curves.png")
    fig4_score_per_robot(data, t2, out / "figures" / "fig4_score_per_robot.png")
    results = {"sweep": data.sweep, "runs": data.runs, "evaluations": data.evals, "table1": t1, "table2": t2,
               "claims": cl, "missing": data.missing, "paper": paper}
    atomic_write_text(out / "results.json", json.dumps(_json_clean(results), indent=1) + "\n")
    path = out / "REPORT.md"
    atomic_write_text(path, render(data, t1, t2, cl, paper))
    return path
