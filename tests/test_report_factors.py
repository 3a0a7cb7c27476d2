"""The convergence pilot's stopping rule and the factor study's table (issue 29, points 3
and 5): both planned sweeps' analyses, checked here on synthetic and committed data."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from ism_lab.report.convergence import budget_rows, converged_budget, mean_curve
from ism_lab.report.factors import difference_of_differences, factor_rows
from ism_lab.report.from_tables import read_table

REPO = Path(__file__).resolve().parent.parent


STEPS = np.arange(1, 101) * 100_000


def curve(f, steps=STEPS):
    return [(int(s), float(f(s))) for s in steps]


def test_a_curve_that_flattens_converges_where_its_last_fifth_gains_under_2_percent():
    # 100 (1 - exp(-s / 1M)): gain over the last 20 % of B is 100 (e^{-0.8B/1M} - e^{-B/1M});
    # under 2 % of the reward from about B = 3.9 M on (3 windows of smoothing move it a little)
    got = converged_budget(curve(lambda s: 100 * (1 - np.exp(-s / 1e6))), tail=0.2, gain=0.02, windows=1)
    assert 3_500_000 <= got <= 4_500_000
    # a line never converges; a flat curve at once
    assert converged_budget(curve(lambda s: s / 1e5), tail=0.2, gain=0.02) is None
    assert converged_budget(curve(lambda s: 50.0), tail=0.2, gain=0.02, windows=1) == 200_000


def test_a_curve_that_climbs_again_has_not_converged_before_the_climb():
    def f(s):  # flat from 2 M to 6 M, then a second rise to 8 M, flat after
        return 100 * min(s, 2e6) / 2e6 + 40 * min(max(s - 6e6, 0), 2e6) / 2e6

    got = converged_budget(curve(f), tail=0.2, gain=0.02, windows=1)
    assert got >= 8_000_000


def test_the_budget_of_a_layout_is_its_slowest_mode():
    fast = {s: curve(lambda x: 100 * (1 - np.exp(-x / 5e5))) for s in (0, 1)}
    slow = {s: curve(lambda x: 100 * (1 - np.exp(-x / 2e6))) for s in (0, 1)}
    rows = budget_rows(
        {("office", "local"): fast, ("office", "shared"): slow},
        ["office"],
        ["local", "shared"],
        tail=0.2,
        gain=0.02,
        windows=1,
    )
    by = {r["method"]: r for r in rows}
    assert by["local"]["budget"] < by["shared"]["budget"] == by["local"]["layout_budget"]
    assert mean_curve({0: [(1, 1.0), (2, 3.0)], 1: [(1, 3.0)]}) == [(1, 2.0)]  # only steps all seeds have


def test_the_difference_of_differences_keeps_its_5_percent_under_the_null():
    """4 groups of 5 seeds with unequal spreads and no effect: 40,000 simulations, the
    false-resolution rate at most 6 % (binomial: at 5 % the sd is 0.11 %, 6 % is 9 sd)."""
    rng = np.random.default_rng(5)
    sds = np.array([20.0, 40.0, 10.0, 30.0])
    g = rng.standard_normal((4, 40_000, 5)) * sds[:, None, None]
    p = difference_of_differences(*g)[3]
    assert 0.03 <= (p < 0.05).mean() <= 0.06


def test_the_factor_table_on_committed_data():
    """The see-through and occlusion office sweeps of one commit as two arms: the table
    gives each method's gain in both, the effect of occlusion on it, Holm over the
    family, and the paper's maximum over seeds beside the means."""
    ref = read_table(REPO / "docs/results/baselines/tables/evaluations.csv")
    arm = read_table(REPO / "docs/results/baselines_occlusion/tables/evaluations.csv")
    rows = factor_rows(("see-through", ref), [("occlusion", arm)])
    assert {r["method"] for r in rows} == {"shared", "mappo", "commnet"} and {r["layout"] for r in rows} == {"office"}
    shared = next(r for r in rows if r["method"] == "shared")
    assert shared["effect"] == pytest.approx(shared["gain"] - shared["reference_gain"])
    assert shared["effect_p_holm"] >= shared["effect_p"]
    local = [
        e["team_score_per_episode"]
        for e in arm
        if e["layout"] == "office" and e["method"] == "local" and e["n_robots"] == 4 and e["actions"] == "sampled"
    ]
    assert shared["max_local"] == max(local)
