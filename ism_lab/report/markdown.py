"""REPORT.md as text: what was run, the claim checked, Table I and Table II beside the
paper's numbers, the figures and the notes on the paper's numbers."""

from __future__ import annotations

import json
from collections.abc import Sequence

from ism_lab.report.cells import ci, f
from ism_lab.report.data import METHOD_NAMES, SweepData
from ism_lab.sweep.config import portable_name
from ism_lab.sweep.progress import fmt_duration


def _killed_note(killed: int, uncounted: int) -> str:
    """What the wall time leaves out: invocations killed before they recorded theirs."""
    if not killed:
        return ""
    parts = []
    if killed - uncounted:
        parts.append(
            f"{killed - uncounted} killed before the end: counted to the last heartbeat, at most a minute short each"
        )
    if uncounted:
        parts.append(f"{uncounted} killed before any heartbeat: not counted")
    return f" ({'; '.join(parts)})"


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
    # an invocation killed outright (SIGKILL, a machine gone) never wrote its wall time:
    # it counts up to its last heartbeat (`alive_s`), or not at all when it left none
    wall = sum(i.get("wall_s") or i.get("alive_s") or 0 for i in invocations)
    killed = [i for i in invocations if i.get("wall_s") is None]
    uncounted = sum(i.get("alive_s") is None for i in killed)
    e = cfg["eval"]
    clusters = sorted({(i.get("cluster") or {}).get("where", "") for i in invocations} - {""})
    hosts = sorted({r["host"] for r in data.runs if r.get("host")})
    lines = [
        "## What was run",
        "",
        f"- Sweep config: `{portable_name(s['config_file'], data.out)}` (name `{cfg['name']}`), base experiment "
        f"`{portable_name(s['experiment_file'], data.out)}`"
        f" with overrides `{json.dumps(cfg['overrides'])}`; the full resolved experiment is in `sweep.json`.",
        f"- Layouts {', '.join(data.layouts)}; modes {', '.join(METHOD_NAMES[x] for x in data.modes)}; "
        f"seeds {', '.join(map(str, s['seeds_list']))}: {trials} trials, {len(data.runs)} trained to the end"
        + (f"; not finished: {', '.join(data.missing)}" if data.missing else "")
        + ".",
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
        f"- Wall time: {fmt_duration(wall)} over {len(invocations)} invocation(s)"
        + _killed_note(len(killed), uncounted)
        + "; training took "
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
    lines = [
        "## The claim, checked (secondary)",
        "",
        "The paper: ISM-Global and ISM-Shared beat Local-MARL in all three scenes and transfer to unseen "
        "team sizes. Below, each comparison with Welch's 95% t interval over seeds (the two methods' seeds "
        "are separate runs); *higher* / *lower* when that interval excludes zero, **uncorrected** for the "
        f"{len(cl)} comparisons of this section: secondary, read them as descriptions, not verdicts."
        + (
            " MAPPO and CommNet, baselines the paper does not run (docs/BASELINES.md), are compared with "
            "Local-MARL the same way."
            if {"mappo", "commnet"} & set(data.modes)
            else ""
        ),
        "",
    ]
    if not cl:
        return lines + ["(no Local-MARL runs in this sweep: nothing to compare with)", ""]
    for kind, title in (
        ("training", "Training (final average reward, method minus Local)"),
        ("evaluation", "Evaluation with the training team size (team score per episode, method minus Local)"),
        ("transfer", "Transfer to unseen team sizes (team score per episode, method minus Local)"),
    ):
        rows = [c for c in cl if c["claim"] == kind]
        if not rows:
            continue
        won = sum("higher" in c["verdict"] for c in rows)
        lost = sum("lower" in c["verdict"] for c in rows)
        lines += [
            f"**{title}**: higher in {won}, lower in {lost}, not resolved in {len(rows) - won - lost} of "
            f"{len(rows)} comparisons.",
            "",
            "| layout | method | robots | difference [95% CI] | inc % vs Local [95% CI] | verdict |",
            "| --- | --- | --- | --- | --- | --- |",
        ]
        for c in rows:
            lines.append(
                f"| {c['layout']} | {METHOD_NAMES[c['method']]} | {c['n_robots'] or ''} | "
                f"{ci(c, 'difference')} | {ci(c, 'inc_pct') if 'inc_pct' in c else ''} | {c['verdict']} |"
            )
        lines.append("")
    lines += [
        f"With {n} seed(s) per method, Welch's interval keeps its 95 % (tests/test_report_coverage.py checks "
        f"it at 5 and 10 seeds with the lab's own seed spreads); {len(cl)} uncorrected comparisons at 5 % each "
        f"still give about {0.05 * len(cl):.1f} false *higher* or *lower* by chance where nothing differs.",
        "",
    ]
    return lines


def _table1_md(t1: list[dict]) -> list[str]:
    lines = [
        "## Table I: average reward during training (4 robots)",
        "",
        "*Max* is the paper's statistic: the highest summary window of the best run (a maximum over "
        "seeds and windows, biased upwards, more so with more seeds). Beside it: each run's final average "
        "reward (mean of its last windows with ended episodes) as the mean over seeds with Student's 95% t "
        "interval, and the interquartile mean (IQM) over seeds (Agarwal et al. 2021) with scipy's BCa bootstrap interval. "
        "*Slow robots*: this lab's earlier world, robots capped at 5 units/s (3 seeds, commit 17926b6; "
        "`static_configs/reference/slow_robots_results.yaml`): max, and final mean [95% CI].",
        "",
        "| layout | method | max (paper's statistic) | paper | mean of per-run max | final, mean [95% CI] "
        "| final, IQM [95% CI] | seeds | slow robots: max; final |",
        "| --- | --- | --- | --- | --- | --- | --- | --- | --- |",
    ]
    for r in t1:
        slow = (
            f"{f(r['slow_world_max_avg_reward'])}; {ci(r, 'slow_world_final_avg_reward')}"
            if r.get("slow_world_max_avg_reward") is not None
            else ""
        )
        lines.append(
            f"| {r['layout']} | {r['method_name']} | {f(r['max_avg_reward'])} "
            f"| {f(r['paper_max_avg_reward'], 0)} | {ci(r, 'max_avg_reward_mean')} "
            f"| {ci(r, 'final_avg_reward_mean')} | {ci(r, 'final_avg_reward_iqm')} | {r['n_seeds']} "
            f"| {slow} |"
        )
    return lines + [""]


def _table2_md(t2: list[dict], actions: str, at: int | None = None) -> list[str]:
    """Table II of the final policies, or (`at`) of the trials' checkpoints at `at` steps."""
    title = f"## Table II: evaluation with 3, 4 and 5 robots (trained with 4; {actions} actions)"
    if at is not None:
        title = (
            f"## Table II at {at:,} agent steps (secondary): the checkpoints of the same trials, evaluated alike "
            f"(`tables/table2_at_{at}.csv`)"
        )
    lines = [
        title,
        "",
        "Per episode of the whole team (evaluation totals / episodes), mean over seeds [95% t CI]. *inc* is "
        "the % increase of the mean team score over Local-MARL's, with Welch's interval in % of Local's mean (uncorrected). *Best seed* "
        "is what the paper shows: the policy of the run with the highest training maximum. *Slow robots*: "
        "the earlier world's team score [95% CI] (see Table I).",
        "",
        "| robots | layout | method | packages | trash | team score [95% CI] | inc % vs Local [95% CI] "
        "| best seed: score (inc %) | paper: packages, trash, inc % | slow robots: team score |",
        "| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |",
    ]
    for r in t2:
        if r["actions"] not in (actions, "scripted"):
            continue
        best = (
            f"{f(r['best_seed_team_score_per_episode'])} ({f(r['best_seed_inc_pct_vs_local'])})"
            if r["best_seed"] is not None
            else ""
        )
        paper = (
            f"{f(r['paper_packages'], 2)}, {f(r['paper_trash'], 2)}, {f(r['paper_inc_pct'], 2)}"
            if r["paper_packages"] is not None
            else ""
        )
        lines.append(
            f"| {r['n_robots']} | {r['layout']} | {r['method_name']} | {ci(r, 'packages_per_episode')} "
            f"| {ci(r, 'trash_per_episode')} | {ci(r, 'team_score_per_episode')} "
            f"| {ci(r, 'inc_pct_vs_local')} | {best} | {paper} "
            f"| {ci(r, 'slow_world_team_score') if r.get('slow_world_team_score') is not None else ''} |"
        )
    return lines + [
        "",
        "The paper's Table II has no 4-robot rows; its text gives 4-robot scores per robot "
        "(Fig. 4), drawn in the figure below. `tables/table2.csv` also holds the other action kind.",
        "",
    ]


def _coverage_md(cov: list[dict]) -> list[str]:
    if not cov:
        return []
    lines = [
        "### What the team observes",
        "",
        f"The share of the items on the floor that at least one robot observes ({cov[0]['n_robots']} robots, "
        "the trained policies' evaluation, mean over seeds [95% CI]): what ISM-Shared holds of what "
        "ISM-Global holds.",
        "",
        "| layout | method | packages % | trash % |",
        "| --- | --- | --- | --- |",
    ]
    for r in cov:
        lines.append(
            f"| {r['layout']} | {r['method_name']} | {ci(r, 'coverage_packages_pct')} | {ci(r, 'coverage_trash_pct')} |"
        )
    return lines + [""]


def _radio_md(radio: list[dict]) -> list[str]:
    if not radio:
        return []
    lines = [
        "### What each method puts on the radio",
        "",
        f"Bytes per robot per decision ({radio[0]['n_robots']} robots, the trained policies' evaluation, mean "
        "over seeds; the encoding is in `ism_lab/ism/bandwidth.py`): *upload* robot to hub (ISM-Shared: its "
        "pose and the items it observes; CommNet: its message), *broadcast* hub to robot (the matrix; "
        "CommNet: the mean of the teammates' messages). Local and MAPPO send nothing while they act.",
        "",
        "| layout | method | upload | broadcast |",
        "| --- | --- | --- | --- |",
    ]
    for r in radio:
        lines.append(f"| {r['layout']} | {r['method_name']} | {f(r['upload_bytes'])} | {f(r['broadcast_bytes'])} |")
    return lines + [""]


def render(
    data: SweepData,
    t1,
    t2,
    cl,
    paper: dict,
    conditions: Sequence[str] = (),
    coverage: Sequence[dict] = (),
    radio: Sequence[dict] = (),
    primary: Sequence[dict] = (),
    at_checkpoints: Sequence[tuple[int, list[dict]]] = (),
    *,
    header: list[str] | None = None,
    what_was_run: list[str] | None = None,
    figures: str = "figures",
    fig3_note: str = "",
) -> str:
    """REPORT.md. A report rebuilt from committed tables (`report/from_tables.py`) passes
    its own header, the first report's "What was run" and where its figures lie."""
    from ism_lab.report.primary import markdown as primary_md

    at = f"{figures}/" if figures else ""
    lines = [f"# ISM-MARL reproduction: `{data.config['name']}`", ""]
    lines += (
        header
        if header is not None
        else [
            "Generated by `ism-lab reproduce` from the run folders in this directory; every number is in "
            "`results.json` and `tables/*.csv`, each row with the run folder it came from (`path`).",
            "",
        ]
    )
    lines += [
        "The primary endpoint, declared in the sweep's config, comes first and is the only verdict corrected "
        "for its family; every section after it is **secondary** (uncorrected intervals, for reading, not for "
        "verdicts).",
        "",
    ]
    lines += primary_md(data, list(primary))
    lines += what_was_run if what_was_run is not None else _what_was_run(data)
    lines += _claims_md(data, cl)
    lines += _table1_md(t1)
    lines += _table2_md(t2, data.config["report"]["actions"])
    for steps, rows in at_checkpoints:
        lines += _table2_md(rows, data.config["report"]["actions"], at=steps)
    lines += _coverage_md(list(coverage))
    lines += _radio_md(list(radio))
    lines += [
        "## Figures",
        "",
        "Fig. 3 (training curves; mean over seeds with a pointwise 95% t band; dashed: the "
        f"baselines' 4-robot score per robot-episode){fig3_note}:",
        "",
        f"![Fig. 3]({at}fig3_training_curves.png)",
        "",
        "Fig. 4 (average score per robot and episode by team size, mean over seeds with 95% t intervals; "
        "x: the paper's 4-robot values):",
        "",
        f"![Fig. 4]({at}fig4_score_per_robot.png)",
        "",
    ]
    lines += list(conditions)
    lines += ["## Notes on the paper's numbers", ""]
    lines += [f"- {note}" for note in paper.get("notes", [])]
    return "\n".join(lines) + "\n"
