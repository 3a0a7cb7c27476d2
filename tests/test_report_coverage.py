"""Do the report's intervals keep their promise? Simulate "no difference" with the lab's
own seed spreads and count how often a comparison comes out resolved.

The spreads: every comparison a committed report makes (a method against Local-MARL in
one layout of one sweep, `docs/results/*/tables/`), with each side's per-seed standard
deviation, of the final training reward (runs.csv) and of the team score with the
training team (evaluations.csv). Under the null both sides draw from distributions with
the same mean and their own spreads: normal, and with the lab's own shape (the pooled
standardised per-seed residuals of all those groups, a few far-off seeds included).

How many simulations: N = 40,000 comparisons per (seeds, shape), the same number for
each of the lab's comparisons (so which spreads were drawn adds no variance). The count
of false resolutions X is binomial(N, rate). For a test whose true rate is 5 %, X has
mean 2,000 and sd 43.6, so X > 2,400 (the 6 % bound) is 9 sd out; at 5.6 % (what Welch
gives with the lab's shape at 5 seeds: 5.4 to 5.8 % over 8 rng seeds; 5.1 to 5.4 % at
10 seeds, 4.5 to 5.0 % for normal seeds) it is 3.5 sd out, chance about 2e-4. For a test whose true rate were 7 %, X has mean 2,800 and sd 51,
so X <= 2,400 is 7.8 sd out: chance below 1e-14. So the test neither fails by luck for
an honest interval nor passes by luck for one that resolves a seventh too often. The old
percentile bootstrap is run beside it as the reference the test must catch (it sat at
about 12 % at 5 seeds), so the test is seen to fail for the kind of interval it guards
against. All of it is vectorised: a few seconds.
"""

from __future__ import annotations

import csv
from pathlib import Path

import numpy as np
import pytest

from ism_lab.report.stats import difference_ci, holm, holm_confidence, welch

RESULTS = Path(__file__).resolve().parent.parent / "docs" / "results"
N = 40_000
ALPHA = 0.05
BOUND = 0.06


def _rows(path: Path) -> list[dict]:
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


def lab_groups() -> dict[tuple, np.ndarray]:
    """(sweep, measure, layout, method) -> per-seed values, from every committed table."""
    groups: dict[tuple, list[float]] = {}
    for tables in sorted(RESULTS.glob("**/tables")):
        sweep = tables.parent.name
        if (tables / "runs.csv").is_file():
            for r in _rows(tables / "runs.csv"):
                groups.setdefault((sweep, "final", r["layout"], r["method"]), []).append(float(r["final_avg_reward"]))
        if (tables / "evaluations.csv").is_file():
            for r in _rows(tables / "evaluations.csv"):
                if r["source"] == "trained" and r["n_robots"] == "4" and r["actions"] == "sampled":
                    groups.setdefault((sweep, "team", r["layout"], r["method"]), []).append(
                        float(r["team_score_per_episode"])
                    )
    return {k: np.array(v) for k, v in groups.items() if len(v) >= 3}


def lab_pairs(groups) -> np.ndarray:
    """[pairs, 2] per-seed sds (method, Local) of every method-vs-Local comparison."""
    out = [
        (v.std(ddof=1), groups[(s, m, lay, "local")].std(ddof=1))
        for (s, m, lay, method), v in groups.items()
        if method != "local" and (s, m, lay, "local") in groups
    ]
    return np.array(out)


def lab_shape(groups) -> np.ndarray:
    """Pooled standardised residuals of all groups: the lab's own seed-to-seed shape."""
    z = [(v - v.mean()) / v.std(ddof=1) for v in groups.values() if v.std(ddof=1) > 0]
    z = np.concatenate(z)
    return z / z.std()


@pytest.fixture(scope="module")
def lab():
    groups = lab_groups()
    pairs = lab_pairs(groups)
    assert len(pairs) >= 30, "the committed tables hold the lab's comparisons"
    return pairs, lab_shape(groups)


def draw(rng, pairs, shape, seeds: int, kind: str):
    """N null comparisons: [N, seeds] for each side, means equal (zero)."""
    sd = pairs[np.arange(N) % len(pairs)]  # every comparison of the lab equally often
    if kind == "normal":
        noise = rng.standard_normal((2, N, seeds))
    else:
        noise = rng.choice(shape, size=(2, N, seeds))
    return noise[0] * sd[:, :1], noise[1] * sd[:, 1:]


def percentile_bootstrap_resolves(a, b, rng, n_boot=400):
    """The report's former interval (resample each side's seeds, 2.5/97.5 % of the
    difference of means): the reference the test must catch."""
    n, s = a.shape
    ia = rng.integers(0, s, (n, n_boot, s))
    ib = rng.integers(0, s, (n, n_boot, s))
    d = np.take_along_axis(a[:, None, :], ia, 2).mean(2) - np.take_along_axis(b[:, None, :], ib, 2).mean(2)
    lo, hi = np.quantile(d, [ALPHA / 2, 1 - ALPHA / 2], axis=1)
    return (lo > 0) | (hi < 0)


@pytest.mark.parametrize("seeds", [5, 10])
@pytest.mark.parametrize("kind", ["normal", "lab shape"])
def test_welch_resolves_a_null_difference_at_most_6_percent_of_the_time(lab, seeds, kind):
    pairs, shape = lab
    rng = np.random.default_rng(seeds)
    a, b = draw(rng, pairs, shape, seeds, kind)
    _, low, high, p = welch(a, b, confidence=1 - ALPHA)
    resolved = (low > 0) | (high < 0)
    assert np.array_equal(resolved, p < ALPHA)  # the interval and the test agree
    rate = resolved.mean()
    assert rate <= BOUND, f"{kind}, {seeds} seeds: false resolutions {rate:.2%}"
    assert rate >= 0.03  # and it is a 5 % test, not one that never resolves anything


def test_the_old_percentile_bootstrap_fails_the_same_check(lab):
    pairs, shape = lab
    rng = np.random.default_rng(0)
    a, b = draw(rng, pairs, shape, 5, "normal")
    rate = percentile_bootstrap_resolves(a[:3000], b[:3000], rng).mean()
    assert rate > 0.09, f"the percentile bootstrap's false resolutions at 5 seeds: {rate:.2%}"


def test_the_report_function_is_the_simulated_one():
    a, b = [130.0, 128.0, 135.0, 131.0, 129.0], [100.0, 104.0, 97.0, 101.0, 120.0]
    est = difference_ci(a, b)
    d, low, high, p = welch(np.array(a), np.array(b))
    assert (est.value, est.low, est.high, est.p) == pytest.approx((d, low, high, p))


def test_holm_keeps_the_family_wise_rate_with_a_shared_local_reference(lab):
    """Four methods against one Local (the occlusion question), 10 seeds, no
    difference anywhere: Holm keeps the chance of any false resolution in the family at
    or below 6 % (binomial bound as above); uncorrected, it is more than twice alpha (12 %
    with the committed tables' spreads: the shared reference makes the four tests
    agree more often, the more so where Local's seeds spread more than the method's, so
    it stays below the 19 % of four independent tests). Holm holds under any dependence.
    """
    pairs, _ = lab
    rng = np.random.default_rng(4)
    sd = pairs[rng.integers(0, len(pairs), N)]
    local = rng.standard_normal((N, 1, 10)) * sd[:, 1:, None]
    methods = rng.standard_normal((N, 4, 10)) * sd[:, :1, None]
    p = welch(methods, np.broadcast_to(local, methods.shape))[3]
    adjusted = np.apply_along_axis(holm, 1, p)
    assert (adjusted < ALPHA).any(axis=1).mean() <= BOUND
    assert (p < ALPHA).any(axis=1).mean() > 2 * ALPHA


def test_holm_by_hand():
    # sorted: 0.005 x4 = 0.02, 0.01 x3 = 0.03, 0.03 x2 = 0.06, 0.04 x1 = 0.04 -> 0.06 (monotone)
    assert holm([0.01, 0.04, 0.03, 0.005]) == pytest.approx([0.03, 0.06, 0.06, 0.02])
    got = holm([0.2, float("nan"), 0.01])  # a comparison without a test is no member
    assert got[0] == pytest.approx(0.2) and np.isnan(got[1]) and got[2] == pytest.approx(0.02)
    assert holm([0.6, 0.9]) == pytest.approx([1.0, 1.0])  # capped at 1
    # each comparison's corrected interval is drawn at Holm's step level
    assert holm_confidence([0.01, 0.04, 0.03, 0.005]) == pytest.approx([1 - 0.05 / 3, 0.95, 1 - 0.05 / 2, 1 - 0.05 / 4])
