"""The report's statistics (t and Welch intervals, IQM, % increase) and the sweep's
progress line / ETA: pure functions, checked against numbers worked out by hand."""

import math

import numpy as np
import pytest

from ism_lab.sweep.progress import Progress, fmt_duration
from scipy import stats

from ism_lab.report.stats import difference_ci, fmt_p, iqm, iqm_ci, mean_ci, percent_increase


# ----------------------------------------------------------------------------- intervals


def test_the_mean_interval_is_students_t():
    x = [98.0, 120.5, 101.2, 87.9, 133.0]
    est = mean_ci(x)
    assert est.value == pytest.approx(np.mean(x))
    half = stats.t.ppf(0.975, 4) * np.std(x, ddof=1) / math.sqrt(5)
    assert (est.low, est.high) == pytest.approx((np.mean(x) - half, np.mean(x) + half))
    assert est.n == 5 and math.isnan(est.p) and "value_p" not in est.as_dict("value")
    assert mean_ci(x, test=True).p == pytest.approx(stats.ttest_1samp(x, 0).pvalue)


def test_interval_edge_cases():
    const = mean_ci([7.0, 7.0, 7.0])
    assert (const.value, const.low, const.high) == (7.0, 7.0, 7.0)
    one = mean_ci([4.2])
    assert (one.value, one.n) == (4.2, 1) and math.isnan(one.low)  # one seed: no interval
    empty = mean_ci([])
    assert empty.n == 0 and math.isnan(empty.value)
    # a seed without a number is missing, not zero
    assert mean_ci([1.0, float("nan"), 3.0]).value == pytest.approx(2.0)
    assert mean_ci([1.0, float("nan"), 3.0]).n == 2


def test_more_seeds_give_a_narrower_interval():
    rng = np.random.default_rng(1)
    small = mean_ci(rng.normal(0, 1, 5))
    large = mean_ci(rng.normal(0, 1, 80))
    assert large.high - large.low < small.high - small.low


# ----------------------------------------------------------------------------- IQM


def test_iqm_of_known_arrays():
    assert iqm([1, 2, 3, 4, 5, 6, 7, 8]) == pytest.approx(4.5)  # mean of 3, 4, 5, 6
    assert iqm([8, 1, 7, 2, 6, 3, 5, 4]) == pytest.approx(4.5)  # order does not matter
    assert iqm([1, 2, 3, 4, 5]) == pytest.approx(3.0)  # 2 and 4 count 3/4 each
    assert iqm([1, 2, 3, 4, 1000]) == pytest.approx(3.0)  # an outlier seed is ignored
    assert iqm([0, 1, 10]) == pytest.approx(7 / 3)  # weights 1/12, 1/3, 1/12 of 1/2
    assert iqm([5.0]) == 5.0
    assert math.isnan(iqm([]))


def test_iqm_matches_dropping_the_outer_quarters_when_n_divides_by_4():
    rng = np.random.default_rng(2)
    x = rng.normal(size=12)
    s = np.sort(x)
    assert iqm(x) == pytest.approx(s[3:9].mean())


def test_iqm_interval_is_robust_to_one_bad_seed():
    good = [100.0, 102.0, 98.0, 101.0, 99.0, 100.5, 99.5, 100.2]
    est = iqm_ci(good + [-500.0], seed=0)
    assert 98.0 <= est.value <= 102.0 and est.low <= est.value <= est.high
    assert mean_ci(good + [-500.0]).value < 40.0  # the mean is not
    assert iqm_ci(good + [-500.0], seed=0) == est  # the same values, the same interval


# ----------------------------------------------------------------------------- % increase


def test_percent_increase_is_the_papers_inc():
    assert percent_increase(110.0, 100.0) == pytest.approx(10.0)
    assert percent_increase(80.0, 100.0) == pytest.approx(-20.0)
    assert math.isnan(percent_increase(5.0, 0.0))
    assert math.isnan(percent_increase(5.0, -3.0))  # a % of a negative score means nothing


def test_difference_intervals():
    ism = [130.0, 128.0, 135.0, 131.0]
    local = [100.0, 104.0, 97.0, 101.0]
    d = difference_ci(ism, local)
    assert d.value == pytest.approx(np.mean(ism) - np.mean(local))
    assert 0 < d.low < d.value < d.high
    assert d.p == pytest.approx(stats.ttest_ind(ism, local, equal_var=False).pvalue)
    r = difference_ci(ism, local, relative=True)
    assert r.value == pytest.approx(100 * (np.mean(ism) - np.mean(local)) / np.mean(local))
    # the % is the difference in % of Local's mean: it resolves exactly when the difference does
    assert (r.low, r.high) == pytest.approx((100 * d.low / np.mean(local), 100 * d.high / np.mean(local)))
    assert r.p == d.p
    overlap = difference_ci([1.0, 5.0, 3.0], [2.0, 4.0, 3.5])
    assert overlap.low < 0 < overlap.high and overlap.p > 0.05
    undefined = difference_ci([5.0, 6.0], [-1.0, 0.5], relative=True)
    assert math.isnan(undefined.value)
    single = difference_ci([5.0], [1.0, 2.0])
    assert single.value == pytest.approx(3.5) and math.isnan(single.low) and math.isnan(single.p)


def test_p_values_print_as_a_report_prints_them():
    assert (fmt_p(0.0412), fmt_p(0.00001), fmt_p(float("nan")), fmt_p(None)) == ("0.041", "<0.001", "—", "—")


# ----------------------------------------------------------------------------- progress


class Clock:
    def __init__(self):
        self.t = 0.0

    def __call__(self):
        return self.t


def test_progress_counts_and_eta():
    clock = Clock()
    p = Progress(slots=2, clock=clock)
    p.add("a", "trial", steps_total=1000)
    p.add("b", "trial", steps_total=1000)
    p.add("c", "trial", steps_total=1000, steps_start=1000, skipped=True)
    p.add("base", "baseline")
    assert p.counts()["waiting"] == 3 and p.counts()["skipped"] == 1
    assert p.eta() == (None, False)  # no speed seen yet
    assert p.update("a", {"event": "started", "host": "n1"})
    p.update("a", {"event": "progress", "phase": "train", "steps": 0})
    clock.t = 10.0
    p.update("a", {"event": "progress", "phase": "train", "steps": 100})  # 10 steps/s
    line = p.line()
    assert "done 1/4 (1 from before)" in line and "running 1: a 100/1000" in line and "waiting 2" in line
    seconds, complete = p.eta()
    # a: 900 steps + b: 1000 steps at 10 steps/s over 2 slots; evaluation times not known yet
    assert seconds == pytest.approx(95.0) and not complete
    assert "+ evaluation" in line
    assert p.update("a", {"event": "progress", "phase": "eval", "done": 1, "total": 6})
    assert "a eval 1/6" in p.line()
    p.update("a", {"event": "finished", "train_s": 100.0, "eval_s": 20.0})
    p.update("base", {"event": "started"})
    p.update("base", {"event": "finished", "eval_s": 4.0})
    seconds, complete = p.eta()
    assert complete and seconds == pytest.approx(1000 / 10 + 20.0)  # only b is left: one slot's work
    p.update("b", {"event": "failed"})
    assert "failed 1" in p.line() and p.eta() == (0.0, True)


def test_durations_read_well():
    assert fmt_duration(None) == "?"
    assert fmt_duration(42) == "42s"
    assert fmt_duration(125) == "2m05s"
    assert fmt_duration(3 * 3600 + 7 * 60) == "3h07m"
