"""Statistics over seeds for the report: the mean with Student's t interval, the
difference of two methods' means with Welch's t interval and p-value, Holm's correction
for a family of comparisons, the interquartile mean (Agarwal et al. 2021, "Deep RL at
the Edge of the Statistical Precipice") and the % increase of one method over another.

Why t and not a percentile bootstrap: with 5 seeds a percentile bootstrap over seeds is
too narrow (it cannot show variation the seeds did not), and with the lab's own seed
spreads it called a difference "resolved" about 12 % of the time when there was none.
Welch's interval keeps its 5 % at 5 and 10 seeds; `tests/test_report_coverage.py`
simulates the null with the spreads of the committed tables and checks it.

Every function takes plain sequences of per-seed values (NaNs are dropped: a seed that
produced no number is missing, not zero) and is deterministic for given values, so the
same run folders always give the same report.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Sequence

import numpy as np
from scipy import stats


@dataclass(frozen=True)
class Estimate:
    """A point estimate with a confidence interval over `n` values (NaN when n == 0);
    `p`: the two-sided p-value of "no difference" where the estimate is a comparison."""

    value: float
    low: float
    high: float
    n: int
    p: float = math.nan

    def as_dict(self, prefix: str) -> dict:
        out = {prefix: self.value, f"{prefix}_low": self.low, f"{prefix}_high": self.high, f"{prefix}_n": self.n}
        return out if math.isnan(self.p) else {**out, f"{prefix}_p": self.p}


NAN_ESTIMATE = Estimate(math.nan, math.nan, math.nan, 0)


def finite(values: Sequence[float] | np.ndarray) -> np.ndarray:
    arr = np.asarray(values, dtype=float).ravel()
    return arr[np.isfinite(arr)]


def mean_ci(values: Sequence[float], *, confidence: float = 0.95, test: bool = False) -> Estimate:
    """The mean over seeds with Student's t interval (n - 1 degrees of freedom); with
    `test`, also the p of a mean of zero (for paired changes: the same policies under
    two settings, paired by seed). One value: no interval; all values equal: the
    interval is that value."""
    x = finite(values)
    if len(x) == 0:
        return NAN_ESTIMATE
    point = float(x.mean())
    if len(x) == 1:
        return Estimate(point, math.nan, math.nan, 1)
    if np.ptp(x) == 0:  # no spread: the own setting again, or a count that never moved
        return Estimate(point, point, point, len(x))
    res = stats.ttest_1samp(x, 0.0)
    band = res.confidence_interval(confidence)
    return Estimate(point, float(band.low), float(band.high), len(x), float(res.pvalue) if test else math.nan)


def welch(values: np.ndarray, baseline: np.ndarray, *, confidence: float = 0.95):
    """Welch's t for mean(values) - mean(baseline) along the last axis (vectorised, so a
    simulation can test thousands of null comparisons at once): (difference, low, high,
    p). Different methods are separate training runs: a seed number does not pair them."""
    values, baseline = np.asarray(values, dtype=float), np.asarray(baseline, dtype=float)
    res = stats.ttest_ind(values, baseline, equal_var=False, axis=-1)
    band = res.confidence_interval(confidence)
    return values.mean(axis=-1) - baseline.mean(axis=-1), band.low, band.high, res.pvalue


def percent_increase(value, base):
    """100 * (value - base) / base: the paper's "inc (%)" of a mean score over Local's.
    Only defined for a positive base (a % of a negative or zero score has no meaning);
    NaN otherwise. Works on scalars and arrays alike."""
    value, base = np.asarray(value, dtype=float), np.asarray(base, dtype=float)
    with np.errstate(divide="ignore", invalid="ignore"):
        out = np.where(base > 0, 100.0 * (value - base) / base, np.nan)
    return float(out) if out.ndim == 0 else out


def difference_ci(
    values: Sequence[float], baseline: Sequence[float], *, relative: bool = False, confidence: float = 0.95
) -> Estimate:
    """mean(values) - mean(baseline) with Welch's t interval and p-value.

    `relative=True`: the same difference in % of the baseline's mean (the paper's "inc"),
    its interval Welch's divided by that mean. So a % and its difference always resolve
    together; the interval leaves out the baseline mean's own uncertainty in the divisor,
    which is second order when the spread across seeds is a few % of the mean (the
    verdict rests on the difference, never on the %)."""
    x, b = finite(values), finite(baseline)
    if len(x) == 0 or len(b) == 0:
        return NAN_ESTIMATE
    n = min(len(x), len(b))
    scale = (100.0 / b.mean() if b.mean() > 0 else math.nan) if relative else 1.0
    point = float((x.mean() - b.mean()) * scale)
    if not math.isfinite(point):
        return Estimate(math.nan, math.nan, math.nan, n)
    if len(x) < 2 or len(b) < 2:
        return Estimate(point, math.nan, math.nan, n)
    if np.ptp(x) == 0 and np.ptp(b) == 0:  # no spread at all: nothing to test against
        return Estimate(point, point, point, n)
    _, low, high, p = welch(x, b, confidence=confidence)
    return Estimate(point, float(low * scale), float(high * scale), n, float(p))


def holm(pvalues: Sequence[float]) -> np.ndarray:
    """Holm's step-down adjusted p-values of one family of comparisons: sorted p_(1) <=
    ... <= p_(m), adjusted p_(i) = max over j <= i of min(1, (m - j + 1) p_(j)). A
    comparison is resolved at level alpha when its adjusted p is below alpha, which
    keeps the chance of any false resolution in the family at alpha. NaNs (comparisons
    without a test) are not members of the family and stay NaN."""
    p = np.asarray(pvalues, dtype=float)
    out = np.full(p.shape, np.nan)
    ok = np.flatnonzero(np.isfinite(p))
    order = ok[np.argsort(p[ok], kind="stable")]
    m = len(order)
    steps = np.minimum(1.0, (m - np.arange(m)) * p[order])
    out[order] = np.maximum.accumulate(steps) if m else steps
    return out


def holm_confidence(pvalues: Sequence[float], confidence: float = 0.95) -> np.ndarray:
    """The confidence of each comparison's corrected interval: Holm tests the i-th
    smallest of m p-values at alpha / (m - i + 1), so its interval is drawn at
    1 - alpha / (m - i + 1) and excludes zero exactly when that step rejects."""
    p = np.asarray(pvalues, dtype=float)
    out = np.full(p.shape, np.nan)
    ok = np.flatnonzero(np.isfinite(p))
    order = ok[np.argsort(p[ok], kind="stable")]
    out[order] = 1.0 - (1.0 - confidence) / (len(order) - np.arange(len(order)))
    return out


def _iqm_weights(n: int) -> np.ndarray:
    """Weight of each of n sorted values in the interquartile mean: the part of its 1/n
    slice of probability that lies between the 25th and 75th percentiles."""
    lo = np.arange(n) / n
    w = np.clip(np.minimum(lo + 1 / n, 0.75) - np.maximum(lo, 0.25), 0.0, None)
    return w / w.sum()


def iqm(values: Sequence[float] | np.ndarray) -> float:
    """Interquartile mean: the mean of the middle 50% of the empirical distribution.

    Each of the n sorted values owns a 1/n slice of probability; values whose slice
    straddles the 25th or 75th percentile count with the part of the slice inside. For n
    a multiple of 4 this is exactly "drop the lowest and highest quarter and average the
    rest" (scipy.stats.trim_mean(x, 0.25), which rliable uses); for the small seed counts
    of RL sweeps (3, 5, 11) it still discards half the mass instead of rounding the cut
    down to nothing (trim_mean of 3 values is the plain mean)."""
    x = np.sort(finite(values))
    return float(x @ _iqm_weights(len(x))) if len(x) else math.nan


def _iqm_rows(x: np.ndarray, axis: int = -1) -> np.ndarray:
    x = np.sort(np.moveaxis(x, axis, -1), axis=-1)
    return x @ _iqm_weights(x.shape[-1])


def iqm_ci(values: Sequence[float], *, confidence: float = 0.95, n_boot: int = 9_999, seed: int = 0) -> Estimate:
    """The IQM over seeds with scipy's BCa bootstrap interval (a secondary, robust
    summary: no verdict rests on it). No interval where BCa has none (fewer than 3
    seeds, or resamples without spread)."""
    x = finite(values)
    if len(x) == 0:
        return NAN_ESTIMATE
    point = iqm(x)
    if len(x) < 3 or np.ptp(x) == 0:
        return Estimate(point, math.nan, math.nan, len(x))
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # BCa's "degenerate distribution" warning: NaNs below
        band = stats.bootstrap(
            (x,),
            _iqm_rows,
            vectorized=True,
            n_resamples=n_boot,
            confidence_level=confidence,
            method="BCa",
            rng=np.random.default_rng(seed),
        ).confidence_interval
    return Estimate(point, float(band.low), float(band.high), len(x))


def fmt_p(p) -> str:
    """A p-value as a report prints it: 3 decimals, "<0.001" below that, "—" when none."""
    if p is None or not math.isfinite(p):
        return "—"
    return "<0.001" if p < 0.001 else f"{p:.3f}"
