"""A study: a declared family of sweep comparisons (`static_configs/studies/*.yaml`), each
an arm (a sweep trained one way) against its base (the same sweep trained another way)
over the same seeds, with one primary endpoint for all of them, Holm-corrected across
the family. Issue 30's interventions study is the first (docs/PLAN.md, section 4).

    ism-lab compare --study static_configs/studies/interventions.yaml --root runs/reproduce \
        --out docs/results/interventions

The rows come from `ism-lab compare`'s pairing (`compare.paired_rows`: Welch's t over
the two sweeps' seeds, which are separate training runs). The **primary** row of a
comparison and method is the condition that evaluates the policy in the layout it
trained in with the study's team (`primary.robots`), as its team score per episode (the
conditions' score per robot and episode times the team: with a fixed team every robot's
episode is the team's). Every primary row of every comparison is one family: Holm's
adjusted p decides, and each difference gets the interval of its Holm step
(`stats.holm_confidence`), which excludes zero exactly when the step resolves it. An arm
*helps* or *hurts* a method only there; otherwise it *does not matter at this power*, and
the interval says how large an effect that leaves possible. Everything else both sweeps
evaluated (other teams, other layouts) is listed as secondary, uncorrected.

    OUT/STUDY.md    the question, the primary table, the secondary rows
    OUT/study.csv   the same rows, with the run folders they came from
"""

from __future__ import annotations

import math
from pathlib import Path

from pydantic import Field

from ism_lab.config import Strict
from ism_lab.errors import UserError
from ism_lab.files import atomic_write_text, read_yaml, validate_section
from ism_lab.report.compare import paired_rows
from ism_lab.report.data import METHOD_NAMES, SweepData, load
from ism_lab.report.stats import difference_ci, fmt_p, holm, holm_confidence, mean_ci

ALPHA = 0.05


class Comparison(Strict):
    name: str = Field(min_length=1)
    base: str = Field(min_length=1, description="the base sweep's output folder, under the study's root")
    other: str = Field(min_length=1, description="the arm's output folder, under the study's root")
    question: str = ""


class Primary(Strict):
    robots: int = Field(4, ge=1, description="the team the primary endpoint is evaluated with")


class Study(Strict):
    name: str = Field(min_length=1)
    question: str = ""
    primary: Primary = Primary()
    comparisons: list[Comparison] = Field(min_length=1)


def load_study(path: str | Path) -> Study:
    study = validate_section(Study, read_yaml(path), str(path))
    names = [c.name for c in study.comparisons]
    if len(set(names)) != len(names):
        raise UserError(f"{path}: two comparisons share a name ({', '.join(sorted(names))})")
    return study


def _sweep(root: Path, folder: str) -> SweepData:
    path = root / folder
    if not (path / "sweep.json").is_file():
        raise UserError(
            f"the study needs the sweep {path}, which holds no sweep.json: run its `ism-lab reproduce` first"
        )
    return load(path)


def _declared_seeds(data: SweepData) -> int:
    return int(data.config["seeds"])


def study_rows(study: Study, root: Path) -> tuple[list[dict], list[dict], list[str]]:
    """(primary rows, secondary rows, what is incomplete): the primary rows with Holm's
    adjusted p and the step's interval across the whole family."""
    primary, secondary, incomplete = [], [], []
    robots = study.primary.robots
    for comp in study.comparisons:
        base, other = _sweep(root, comp.base), _sweep(root, comp.other)
        for data in (base, other):
            if data.missing:
                incomplete.append(f"{comp.name}: {data.out.name} lacks {len(data.missing)} trial(s)")
        for r in paired_rows(base, other):
            r = {"comparison": comp.name, **r}
            is_primary = r["robots"] == robots and r["set"] == {"layout": r["layout"]}
            if not is_primary:
                secondary.append(r)
                continue
            declared = min(_declared_seeds(base), _declared_seeds(other))
            if min(r["seeds_base"], r["seeds_other"]) < declared:
                incomplete.append(
                    f"{comp.name}, {METHOD_NAMES[r['method']]}: {r['seeds_base']} / {r['seeds_other']} "
                    f"of {declared} seeds"
                )
            if r["seed_numbers_base"] != r["seed_numbers_other"]:
                incomplete.append(f"{comp.name}, {METHOD_NAMES[r['method']]}: the two sweeps' seeds differ")
            primary.append(r)
    conf = 0.95
    adjusted = holm([r.get("difference_p", math.nan) for r in primary])
    levels = holm_confidence([r.get("difference_p", math.nan) for r in primary], 1 - ALPHA)
    for r, p_holm, level in zip(primary, adjusted, levels):
        a = [robots * v for v in r["scores_base"]]
        b = [robots * v for v in r["scores_other"]]
        r.update(mean_ci(a, confidence=conf).as_dict("team_base"))
        r.update(mean_ci(b, confidence=conf).as_dict("team_other"))
        r.update(difference_ci(b, a, confidence=conf).as_dict("team_difference"))
        held = difference_ci(b, a, confidence=float(level)) if math.isfinite(level) else None
        r["team_difference_holm_low"] = held.low if held else math.nan
        r["team_difference_holm_high"] = held.high if held else math.nan
        r["holm_confidence"] = float(level)
        r["difference_p_family_holm"] = float(p_holm)
        r["verdict"] = verdict(r)
    return primary, secondary, incomplete


def verdict(r: dict) -> str:
    p = r.get("difference_p_family_holm", math.nan)
    if not math.isfinite(p):
        return "no test"
    if p >= ALPHA:
        return "does not matter at this power"
    return "helps" if r["team_difference"] > 0 else "hurts"


def _f(v: float, digits: int = 2) -> str:
    return "—" if v is None or not math.isfinite(v) else f"{v:.{digits}f}"


def _ci(r: dict, key: str, low: str | None = None, high: str | None = None) -> str:
    lo, hi = r.get(low or f"{key}_low", math.nan), r.get(high or f"{key}_high", math.nan)
    return f"{_f(r[key])} [{_f(lo)}, {_f(hi)}]"


def markdown(study: Study, primary: list[dict], secondary: list[dict], incomplete: list[str], root: Path) -> str:
    m = len([r for r in primary if math.isfinite(r.get("difference_p", math.nan))])
    lines = [
        f"# Study `{study.name}`",
        "",
        study.question,
        "",
        f"Generated by `ism-lab compare --study` from the sweeps under `{root}`; every number is in `study.csv`, "
        "each row with the run folders it came from.",
        "",
    ]
    if incomplete:
        lines += ["**Incomplete: not yet the declared study.**", ""] + [f"- {x}" for x in incomplete] + [""]
    lines += [
        f"## Primary endpoint: team score per episode, {study.primary.robots} robots, in the layout trained on",
        "",
        f"Arm minus base, per method: Welch's t over the two sweeps' seeds. One family of {m} comparisons, "
        "Holm-corrected; *corrected interval*: the interval of the comparison's Holm step (it excludes 0 "
        "exactly when the step resolves it). *helps* / *hurts* only where the Holm p is below 0.05; "
        "otherwise *does not matter at this power*, and the corrected interval says how large an effect "
        "that leaves possible.",
        "",
        "| comparison | question | method | seeds | base [95% CI] | arm [95% CI] | arm - base [95% CI] "
        "| corrected interval | p | Holm p | verdict |",
        "| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |",
    ]
    questions = {c.name: c.question for c in study.comparisons}
    for r in primary:
        lines.append(
            f"| {r['comparison']} | {questions[r['comparison']]} | {METHOD_NAMES[r['method']]} | "
            f"{r['seeds_base']} / {r['seeds_other']} | {_ci(r, 'team_base')} | {_ci(r, 'team_other')} | "
            f"{_ci(r, 'team_difference')} | "
            f"[{_f(r['team_difference_holm_low'])}, {_f(r['team_difference_holm_high'])}] "
            f"({r['holm_confidence']:.2%}) | {fmt_p(r.get('difference_p'))} | "
            f"{fmt_p(r['difference_p_family_holm'])} | {r['verdict']} |"
        )
    if not primary:
        lines.append(
            "| (no primary row: the sweeps have no condition in their own layout with this team) |" + " |" * 10
        )
    lines += [
        "",
        "## Secondary (uncorrected; score per robot and episode)",
        "",
        "| comparison | layout | method | condition | robots | seeds | base | arm | arm - base [95% CI] | p |",
        "| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |",
    ]
    for r in secondary:
        lines.append(
            f"| {r['comparison']} | {r['layout']} | {METHOD_NAMES[r['method']]} | {r['condition']} | {r['robots']} | "
            f"{r['seeds_base']} / {r['seeds_other']} | {_f(r['base'])} | {_f(r['other'])} | "
            f"{_ci(r, 'difference')} | {fmt_p(r.get('difference_p'))} |"
        )
    return "\n".join(lines) + "\n"


def write_study(path: str | Path, root: Path, out: Path | None = None) -> Path:
    """The study's STUDY.md and study.csv (in `out`, default ROOT/study_<name>); returns STUDY.md."""
    from ism_lab.report.write import csv_text

    study = load_study(path)
    root = Path(root)
    primary, secondary, incomplete = study_rows(study, root)
    out = Path(out) if out else root / f"study_{study.name}"
    out.mkdir(parents=True, exist_ok=True)
    atomic_write_text(
        out / "study.csv",
        csv_text([{"endpoint": "primary", **r} for r in primary] + [{"endpoint": "secondary", **r} for r in secondary]),
    )
    md = out / "STUDY.md"
    atomic_write_text(md, markdown(study, primary, secondary, incomplete, root))
    return md
