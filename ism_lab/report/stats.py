"""Statistics over seeds for the report: the mean with a percentile bootstrap interval,
the interquartile mean (Agarwal et al. 2021, "Deep RL at the Edge of the Statistical
Precipice"), and the % increase of one method over another.

Every function takes plain sequences of per-seed values (NaNs are dropped: a seed that
produced no number is missing, not zero) and is deterministic for a given `seed`, so the
same run folders always give the same report.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable, Sequence

import numpy as np


@dataclass(frozen=True)
class Estimate:
    """A point estimate with a confidence interval over `n` values (NaN when n == 0)."""

    value: float
    low: float
    high: float
    n: int

    def as_dict(self, prefix: str) -> dict:
        return {prefix: self.value, f"{prefix}_low": self.low, f"{prefix}_high": self.high, f"{prefix}_n": self.n}


NAN_ESTIMATE = Estimate(math.nan, math.nan, math.nan, 0)


def finite(values: Sequence[float]) -> np.ndarray:
    arr = np.asarray(values, dtype=float).ravel()
    return arr[np.isfinite(arr)]


def _iqm_weights(n: int) -> np.ndarray:
    """Weight of each of n sorted values in the interquartile mean: the part of its 1/n
    slice of probability that lies between the 25th and 75th percentiles."""
    lo = np.arange(n) / n
    w = np.clip(np.minimum(lo + 1 / n, 0.75) - np.maximum(lo, 0.25), 0.0, None)
    return w / w.sum()


def iqm(values: Sequence[float]) -> float:
    """Interquartile mean: the mean of the middle 50% of the empirical distribution.

    Each of the n sorted values owns a 1/n slice of probability; values whose slice
    straddles the 25th or 75th percentile count with the part of the slice inside. For n
    a multiple of 4 this is exactly "drop the lowest and highest quarter and average the
    rest" (scipy.stats.trim_mean(x, 0.25), which rliable uses); for the small seed counts
    of RL sweeps (3, 5, 11) it still discards half the mass instead of rounding the cut
    down to nothing (trim_mean of 3 values is the plain mean)."""
    x = np.sort(finite(values))
    return float(x @ _iqm_weights(len(x))) if len(x) else math.nan


def _resample(x: np.ndarray, n_boot: int, rng: np.random.Generator) -> np.ndarray:
    """[n_boot, n] bootstrap samples of x (with replacement)."""
    return x[rng.integers(0, len(x), size=(n_boot, len(x)))]


def _stat_rows(samples: np.ndarray, stat: Callable) -> np.ndarray:
    """`stat` of every row of the [n_boot, n] resamples (vectorised for mean and IQM)."""
    if stat is np.mean:
        return samples.mean(axis=1)
    if stat is iqm:
        return np.sort(samples, axis=1) @ _iqm_weights(samples.shape[1])
    return np.array([stat(row) for row in samples])


def bootstrap_ci(values: Sequence[float], stat: Callable = np.mean, *, confidence: float = 0.95,
                 n_boot: int = 10_000, seed: int = 0) -> Estimate:
    """`stat` of the values with a percentile bootstrap interval (resampling seeds).

    With few seeds the percentile interval is too narrow (it cannot see variation the
    sample did not show); the report says so next to the numbers."""
    x = finite(values)
    if len(x) == 0:
        return NAN_ESTIMATE
    point = float(stat(x))
    if len(x) == 1:
        return Estimate(point, point, point, 1)
    rng = np.random.default_rng(seed)
    dist = _stat_rows(_resample(x, n_boot, rng), stat)
    alpha = (1.0 - confidence) / 2
    low, high = np.quantile(dist, [alpha, 1.0 - alpha])
    # the point estimate of a skewed statistic can fall a hair outside a percentile
    # interval of its own resamples; widen so the interval always holds it
    return Estimate(point, float(min(low, point)), float(max(high, point)), len(x))


def iqm_ci(values: Sequence[float], **kw) -> Estimate:
    return bootstrap_ci(values, iqm, **kw)


def percent_increase(value, base):
    """100 * (value - base) / base: the paper's "inc (%)" of a mean score over Local's.
    Only defined for a positive base (a % of a negative or zero score has no meaning);
    NaN otherwise. Works on scalars and arrays alike."""
    value, base = np.asarray(value, dtype=float), np.asarray(base, dtype=float)
    with np.errstate(divide="ignore", invalid="ignore"):
        out = np.where(base > 0, 100.0 * (value - base) / base, np.nan)
    return float(out) if out.ndim == 0 else out


def difference_ci(values: Sequence[float], baseline: Sequence[float], *, relative: bool = False,
                  confidence: float = 0.95, n_boot: int = 10_000, seed: int = 0) -> Estimate:
    """mean(values) - mean(baseline) (or the % increase, `relative=True`) with a
    bootstrap interval that resamples the two groups of seeds independently: different
    modes are separate training runs, so a seed number does not pair them.

    A % increase whose resampled baseline mean is not positive in more than the
    interval's tail mass has no finite interval: low and high are NaN then."""
    x, b = finite(values), finite(baseline)
    if len(x) == 0 or len(b) == 0:
        return NAN_ESTIMATE
    compute = percent_increase if relative else np.subtract
    point = float(compute(x.mean(), b.mean()))
    n = min(len(x), len(b))
    if not math.isfinite(point):
        return Estimate(math.nan, math.nan, math.nan, n)
    if len(x) == 1 and len(b) == 1:
        return Estimate(point, point, point, 1)
    rng = np.random.default_rng(seed)
    dist = compute(_resample(x, n_boot, rng).mean(axis=1), _resample(b, n_boot, rng).mean(axis=1))
    alpha = (1.0 - confidence) / 2
    if np.mean(~np.isfinite(dist)) > alpha:
        return Estimate(point, math.nan, math.nan, n)
    dist = dist[np.isfinite(dist)]  # the interval is conditional on a positive resampled base
    low, high = np.quantile(dist, [alpha, 1.0 - alpha])
    return Estimate(point, float(min(low, point)), float(max(high, point)), n)
