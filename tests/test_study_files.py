"""Issue 30's study, declared before it runs (docs/PLAN.md, "Interventions"): every shipped
schedule loads, and each arm's sweep (its base sweep with the schedule) is checked whole,
as `ism-lab reproduce --plan` checks it, so a file that would fail after hours of the
study's other sweeps fails here."""

from pathlib import Path

import pytest

from ism_lab.sweep.config import load_sweep

REPO = Path(__file__).resolve().parent.parent
SCHEDULES = REPO / "static_configs" / "schedules"
EXPERIMENTS = REPO / "static_configs" / "experiments"
ARMS = {  # schedule -> the base sweep its arm runs with (docs/PLAN.md)
    "team_4_6_3": "interventions_open",
    "curriculum_open_office": "interventions_office",
    "help_first_half": "interventions_office",
    "doors_office": "interventions_office",
}


def test_every_shipped_schedule_is_an_arm_of_the_study():
    assert {p.stem for p in SCHEDULES.glob("*.yaml")} == set(ARMS)


@pytest.mark.parametrize("schedule", sorted(ARMS))
def test_each_arm_is_checked_whole_before_it_runs(schedule):
    sweep = load_sweep(EXPERIMENTS / f"{ARMS[schedule]}.yaml", schedule=str(SCHEDULES / f"{schedule}.yaml"))
    assert sweep.schedule is not None and len(sweep.schedule) >= 1
    assert sweep.config.seeds == 5 and sweep.config.modes == ["local", "shared"]


@pytest.mark.parametrize("base", sorted(set(ARMS.values())))
def test_the_study_bases_are_the_factor_studys_reference_trials(tmp_path, base):
    """The two base sweeps take factors_fast's Local and ISM-Shared trials (`--reuse`):
    each of their trials has one there with the same folder name and a config that
    trains the same (only what is evaluated differs)."""
    from ism_lab.sweep.plan import _training_differences, tasks_of

    reference = {t.name: t for t in tasks_of(load_sweep(EXPERIMENTS / "factors_fast.yaml"), tmp_path)}
    for task in tasks_of(load_sweep(EXPERIMENTS / f"{base}.yaml"), tmp_path):
        assert task.name in reference, task.name
        assert _training_differences(reference[task.name].config, task.config) == [], task.name
