"""Estimates, bootstrap intervals, tests and effect sizes for the figures and the replication
report (scipy.stats only).

The paper plots means over ten seeds with one standard error shaded (Figs. 3-5): :func:`mean_sem`,
:func:`wilson_interval` and :func:`cumulative_successes` draw those curves. The report
(REPLICATION_SPEC §6) gives each claim an effect and a bootstrap confidence interval from
:func:`contrast_ci` (judged by :mod:`pegexplore.stats.verdicts`). Intervals are BCa
(``scipy.stats.bootstrap``), falling back to the percentile interval where BCa is undefined
(the method used is recorded); groups are resampled independently (seeds are independent);
every resampling draws from an explicit seed, so the same inputs give the same numbers.

rliable (IQM, stratified bootstrap) is the field's reference but is not used (REPLICATION_SPEC
§5): :func:`iqm` and :func:`bootstrap_ci` give the same estimates with scipy.
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Callable, Sequence
from typing import Any, Literal, NamedTuple

import numpy as np
from scipy import stats as st

from ..seeding import spawn

__all__ = [
    "CI",
    "MannWhitney",
    "bootstrap_ci",
    "cohens_d",
    "contrast_ci",
    "cumulative_successes",
    "diff_ci",
    "iqm",
    "mann_whitney",
    "mean_sem",
    "probability_of_superiority",
    "wilson_interval",
]

Statistic = Callable[..., Any]
"""A statistic ``f(x, axis=-1)`` (vectorised, like ``np.mean``)."""


def _sample(x: Any, name: str = "x") -> np.ndarray:
    a = np.asarray(x, dtype=np.float64).ravel()
    if not np.all(np.isfinite(a)):
        raise ValueError(f"{name} has NaN/inf values")
    return a


def _rng(rng: np.random.Generator | int) -> np.random.Generator:
    return rng if isinstance(rng, np.random.Generator) else spawn(int(rng), "bootstrap")


# ---------------------------------------------------------------------------------------------
# Curves (Figs. 3-5)
# ---------------------------------------------------------------------------------------------
def mean_sem(curves: Any) -> tuple[np.ndarray, np.ndarray]:
    """Mean over seeds and its standard error, ``std(ddof=1) / sqrt(seeds)``, per time point.

    ``curves`` has shape ``(seeds, T)``; the paper shades "one standard deviation of the mean
    estimator" (Sec. V-A). With one seed the standard error is ``nan`` (nothing is shaded).
    """
    c = np.asarray(curves, dtype=np.float64)
    if c.ndim != 2 or c.shape[0] == 0:
        raise ValueError(f"curves must have shape (seeds, T) with seeds >= 1, got {c.shape}")
    if not np.all(np.isfinite(c)):
        raise ValueError("curves have NaN/inf values")
    mean = c.mean(axis=0)
    if c.shape[0] < 2:
        return mean, np.full_like(mean, np.nan)
    return mean, c.std(axis=0, ddof=1) / math.sqrt(c.shape[0])


def wilson_interval(successes: Any, n: Any, confidence: float = 0.95
                    ) -> tuple[np.ndarray, np.ndarray]:
    """Wilson score interval of a binomial proportion ``successes / n``, elementwise (Fig. 5's
    band: the ratio of seeds whose policy succeeds, seeds as independent trials). Where
    ``n == 0`` both bounds are NaN. Equals ``scipy.stats.binomtest(k, n).proportion_ci(
    confidence, method="wilson")``."""
    k = np.asarray(successes, dtype=np.float64)
    m = np.asarray(n, dtype=np.float64)
    if np.any(k < 0) or np.any(k > m):
        raise ValueError("successes must lie in [0, n]")
    z = float(st.norm.ppf(0.5 + confidence / 2))
    with np.errstate(invalid="ignore", divide="ignore"):
        p = k / m
        centre = (p + z * z / (2 * m)) / (1 + z * z / m)
        half = z / (1 + z * z / m) * np.sqrt(p * (1 - p) / m + z * z / (4 * m * m))
    return np.clip(centre - half, 0.0, 1.0), np.clip(centre + half, 0.0, 1.0)


def cumulative_successes(success: Any) -> np.ndarray:
    """Cumulative count of successful episodes per seed (Fig. 3's y axis), ``(seeds, episodes)``.

    ``success`` is boolean (or 0/1) of shape ``(seeds, episodes)``: episode e of a seed ended in
    a terminal state (both pegs in).
    """
    s = np.asarray(success)
    if s.ndim != 2:
        raise ValueError(f"success must have shape (seeds, episodes), got {s.shape}")
    if s.dtype != bool and not np.isin(s, (0, 1)).all():
        raise ValueError("success must be boolean or 0/1")
    return np.cumsum(s.astype(np.int64), axis=1)


# ---------------------------------------------------------------------------------------------
# Estimates and intervals
# ---------------------------------------------------------------------------------------------
def iqm(x: Any, axis: int | None = None) -> Any:
    """Interquartile mean: the mean of the middle 50% (``scipy.stats.trim_mean(x, 0.25)``).

    ``axis=None`` flattens; a given axis makes it usable as a vectorised bootstrap statistic.
    """
    a = np.asarray(x, dtype=np.float64)
    return st.trim_mean(a.ravel() if axis is None else a, 0.25, axis=0 if axis is None else axis)


class CI(NamedTuple):
    """A point estimate with its confidence interval and the method that gave it."""

    estimate: float
    low: float
    high: float
    method: str


def contrast_ci(
    samples: Sequence[Any],
    weights: Sequence[float],
    stat: Statistic = np.mean,
    confidence: float = 0.95,
    n_resamples: int = 9999,
    rng: np.random.Generator | int = 0,
    method: Literal["BCa", "percentile"] = "BCa",
) -> CI:
    """Bootstrap CI of ``sum_k weights[k] * stat(samples[k])``, each sample resampled
    independently (``scipy.stats.bootstrap`` with several samples, ``paired=False``).

    ``stat`` must accept ``axis`` (``np.mean``, ``np.median``, :func:`iqm`). If every sample is
    constant the interval is the point itself (method ``"degenerate"``); if BCa is undefined
    the percentile interval is returned (method ``"percentile"``).
    """
    xs = [_sample(s, f"samples[{k}]") for k, s in enumerate(samples)]
    if len(xs) != len(weights) or not xs:
        raise ValueError(f"{len(xs)} samples but {len(weights)} weights")
    if not 0 < confidence < 1:
        raise ValueError(f"confidence must be in (0, 1), got {confidence}")
    w = np.asarray(weights, dtype=np.float64)

    def contrast(*arrays: np.ndarray, axis: int = -1) -> np.ndarray:
        return sum(wk * np.asarray(stat(a, axis=axis)) for wk, a in zip(w, arrays, strict=True))

    estimate = float(contrast(*xs))
    if min(len(x) for x in xs) < 2:
        return CI(estimate, math.nan, math.nan, "too few")
    if all(np.ptp(x) == 0 for x in xs):
        return CI(estimate, estimate, estimate, "degenerate")
    gen = _rng(rng)
    for m in ([method, "percentile"] if method == "BCa" else [method]):
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", st.DegenerateDataWarning)
            warnings.simplefilter("ignore", RuntimeWarning)
            res = st.bootstrap(tuple(xs), contrast, n_resamples=n_resamples, vectorized=True,
                               paired=False, confidence_level=confidence, method=m, rng=gen)
        lo, hi = float(res.confidence_interval.low), float(res.confidence_interval.high)
        if math.isfinite(lo) and math.isfinite(hi):
            return CI(estimate, lo, hi, m)
    return CI(estimate, math.nan, math.nan, "undefined")


def bootstrap_ci(
    x: Any,
    stat: Statistic = np.mean,
    confidence: float = 0.95,
    n_resamples: int = 9999,
    rng: np.random.Generator | int = 0,
    method: Literal["BCa", "percentile"] = "BCa",
) -> CI:
    """Bootstrap CI of ``stat(x)`` over one group of seeds (BCa by default, see
    :func:`contrast_ci`); deterministic given ``rng`` (a Generator or a seed)."""
    return contrast_ci([x], [1.0], stat, confidence, n_resamples, rng, method)


def diff_ci(
    a: Any,
    b: Any,
    stat: Statistic = np.mean,
    confidence: float = 0.95,
    n_resamples: int = 9999,
    rng: np.random.Generator | int = 0,
    method: Literal["BCa", "percentile"] = "BCa",
) -> CI:
    """Bootstrap CI of ``stat(a) - stat(b)`` for two independent groups of seeds."""
    return contrast_ci([a, b], [1.0, -1.0], stat, confidence, n_resamples, rng, method)


# ---------------------------------------------------------------------------------------------
# Tests and effect sizes
# ---------------------------------------------------------------------------------------------
class MannWhitney(NamedTuple):
    """Mann-Whitney U of ``a`` vs ``b``: U of ``a``, p value, and ``auc = U / (n_a n_b)``."""

    u: float
    p: float
    auc: float


def mann_whitney(
    a: Any, b: Any, alternative: Literal["two-sided", "greater", "less"] = "two-sided"
) -> MannWhitney:
    """``scipy.stats.mannwhitneyu(a, b)`` (exact for small samples without ties, otherwise the
    normal approximation with continuity correction), with the probability of superiority."""
    x, y = _sample(a, "a"), _sample(b, "b")
    if len(x) == 0 or len(y) == 0:
        raise ValueError("mann_whitney needs non-empty samples")
    res = st.mannwhitneyu(x, y, alternative=alternative)
    return MannWhitney(float(res.statistic), float(res.pvalue),
                       float(res.statistic) / (len(x) * len(y)))


def probability_of_superiority(a: Any, b: Any) -> float:
    """P(A > B) + P(A = B) / 2 for a random seed of each group (the AUC, equal to U_a /
    (n_a n_b)); 0.5 means no difference, 1 means every seed of ``a`` beats every seed of ``b``."""
    x, y = _sample(a, "a"), _sample(b, "b")
    if len(x) == 0 or len(y) == 0:
        raise ValueError("probability_of_superiority needs non-empty samples")
    d = x[:, None] - y[None, :]
    return float(np.mean(d > 0) + 0.5 * np.mean(d == 0))


def cohens_d(a: Any, b: Any) -> float:
    """(mean a - mean b) / pooled standard deviation (ddof=1); ``nan`` if it is undefined."""
    x, y = _sample(a, "a"), _sample(b, "b")
    if len(x) < 2 or len(y) < 2:
        return math.nan
    pooled = ((len(x) - 1) * x.var(ddof=1) + (len(y) - 1) * y.var(ddof=1)) / (len(x) + len(y) - 2)
    diff = x.mean() - y.mean()
    if pooled == 0:
        return 0.0 if diff == 0 else math.copysign(math.inf, diff)
    return float(diff / math.sqrt(pooled))
