"""The statistics' contracts at their edges (each check kills mutants that the known-value
tests in test_stats.py let through; `make mutation`): error messages naming the argument,
small-sample boundaries, the interval fallbacks and the verdict's detail text."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy import stats as st

from pegexplore.seeding import spawn
from pegexplore.stats import estimates as s
from pegexplore.stats import verdicts as sv

X = np.array([3.0, 5.0, 4.0, 9.0, 7.0])
Y = np.array([1.0, 2.0, 6.0, 2.0])
Z = np.random.default_rng(1).normal(size=40)  # many distinct resample means: seeds show


def test_cohens_d_is_the_pooled_formula_with_unequal_groups() -> None:
    pooled = (4 * X.var(ddof=1) + 3 * Y.var(ddof=1)) / 7
    assert s.cohens_d(X, Y) == pytest.approx((X.mean() - Y.mean()) / math.sqrt(pooled))
    assert s.cohens_d(Y, X) == pytest.approx(-s.cohens_d(X, Y))
    assert math.isfinite(s.cohens_d([1.0, 2.0], [3.0, 5.0]))  # two seeds suffice
    assert math.isnan(s.cohens_d([1.0], X)) and math.isnan(s.cohens_d(X, [1.0]))
    assert s.cohens_d([2.0, 2.0], [2.0, 2.0]) == 0.0
    assert s.cohens_d([3.0, 3.0], [2.0, 2.0]) == math.inf
    assert s.cohens_d([1.0, 1.0], [2.0, 2.0]) == -math.inf


@pytest.mark.parametrize("fn", [s.cohens_d, s.mann_whitney, s.probability_of_superiority])
def test_two_sample_functions_name_the_bad_argument(fn) -> None:
    with pytest.raises(ValueError, match=r"^a has NaN/inf values$"):
        fn([1.0, math.nan], [1.0, 2.0])
    with pytest.raises(ValueError, match=r"^b has NaN/inf values$"):
        fn([1.0, 2.0], [1.0, math.inf])


def test_empty_samples_are_rejected_by_the_rank_statistics() -> None:
    for a, b in (([], [1.0]), ([1.0], [])):
        with pytest.raises(ValueError, match=r"^mann_whitney needs non-empty samples$"):
            s.mann_whitney(a, b)
        with pytest.raises(ValueError,
                           match=r"^probability_of_superiority needs non-empty samples$"):
            s.probability_of_superiority(a, b)


def test_mann_whitney_is_scipys_with_its_alternative() -> None:
    for alt in ("two-sided", "greater", "less"):
        res = st.mannwhitneyu(X, Y, alternative=alt)
        mw = s.mann_whitney(X, Y, alternative=alt)
        assert (mw.u, mw.p) == (pytest.approx(res.statistic), pytest.approx(res.pvalue))
        assert mw.auc == pytest.approx(res.statistic / 20)
    assert s.mann_whitney(X, Y).p == pytest.approx(st.mannwhitneyu(X, Y).pvalue)
    brute = np.mean([(x > y) + 0.5 * (x == y) for x in X for y in Y])
    assert s.probability_of_superiority(X, Y) == pytest.approx(brute)


def test_mean_sem_shapes_and_messages() -> None:
    mean, sem = s.mean_sem([[1.0, 2.0, 3.0]])  # one seed, three time points
    assert mean.tolist() == [1.0, 2.0, 3.0] and np.isnan(sem).all()
    _, sem = s.mean_sem([[1.0], [3.0]])  # two seeds, one time point
    assert sem.tolist() == [pytest.approx(1.0)]
    with pytest.raises(ValueError, match=r"seeds >= 1, got \(0, 4\)"):
        s.mean_sem(np.zeros((0, 4)))
    with pytest.raises(ValueError, match=r"^curves have NaN/inf values$"):
        s.mean_sem([[1.0, math.nan]])


def test_cumulative_successes_counts_in_integers() -> None:
    out = s.cumulative_successes(np.array([[True, False, True]]))
    assert out.dtype == np.int64 and out.tolist() == [[1, 1, 2]]
    with pytest.raises(ValueError, match=r"^success must be boolean or 0/1$"):
        s.cumulative_successes([[0, 2]])


def test_iqm_without_axis_flattens() -> None:
    a = np.array([[1.0, 2.0, 3.0, 4.0], [10.0, 20.0, 30.0, 40.0]])
    assert s.iqm(a) == pytest.approx(st.trim_mean(a.ravel(), 0.25))


def test_bootstrap_defaults_seed_and_method() -> None:
    ref = st.bootstrap((Z,), np.mean, n_resamples=9999, method="BCa",
                       rng=spawn(0, "bootstrap"), confidence_level=0.95)
    ci = s.bootstrap_ci(Z)
    assert ci.method == "BCa"
    assert (ci.low, ci.high) == (ref.confidence_interval.low, ref.confidence_interval.high)
    assert s.bootstrap_ci(Z, rng=3) == s.bootstrap_ci(Z, rng=spawn(3, "bootstrap"))
    assert s.bootstrap_ci(Z, n_resamples=999) != ci
    narrow = s.bootstrap_ci(Z, confidence=0.5)
    assert ci.low < narrow.low < narrow.high < ci.high
    pct = s.bootstrap_ci(Z, method="percentile")
    ref = st.bootstrap((Z,), np.mean, n_resamples=9999, method="percentile",
                       rng=spawn(0, "bootstrap"))
    assert pct.method == "percentile" and pct.low == ref.confidence_interval.low
    diff = s.diff_ci(Z, Z[:20] + 1)
    ref = st.bootstrap((Z, Z[:20] + 1), lambda a, b, axis=-1: a.mean(axis) - b.mean(axis),
                       n_resamples=9999, method="BCa", rng=spawn(0, "bootstrap"), paired=False)
    assert diff.method == "BCa" and diff.low == pytest.approx(ref.confidence_interval.low)
    v = sv.verdict("c", Z, Z[:20] + 1)
    assert (v.ci_low, v.ci_high) == (diff.low, diff.high)


def test_bootstrap_falls_back_to_percentile_then_undefined() -> None:
    x = [0.0] * 6 + [1.0] * 4  # BCa of the median is undefined here
    ci = s.bootstrap_ci(x, stat=np.median)
    ref = st.bootstrap((np.array(x),), np.median, n_resamples=9999, method="percentile",
                       rng=spawn(0, "bootstrap"))
    assert ci.method == "percentile"
    assert (ci.low, ci.high) == (ref.confidence_interval.low, ref.confidence_interval.high)
    bad = s.contrast_ci([[1.0, 2.0, 3.0]], [math.inf])  # no finite interval at all
    assert bad.estimate == math.inf and bad.method == "undefined"
    assert math.isnan(bad.low) and math.isnan(bad.high)


def test_contrast_ci_boundaries_and_messages() -> None:
    assert s.diff_ci([1.0, 2.0], [3.0, 5.0]).method == "BCa"  # two seeds per group suffice
    few = s.diff_ci([1.0], X)
    assert few.method == "too few" and math.isnan(few.low) and math.isnan(few.high)
    assert s.diff_ci(X, [2.0, 2.0]).method == "BCa"  # one constant group is not degenerate
    for bad in (0.0, 1.0, 1.5):
        with pytest.raises(ValueError, match=rf"^confidence must be in \(0, 1\), got {bad}$"):
            s.bootstrap_ci(X, confidence=bad)
    with pytest.raises(ValueError, match=r"^2 samples but 1 weights$"):
        s.contrast_ci([X, Y], [1.0])
    with pytest.raises(ValueError, match=r"^samples\[1\] has NaN/inf values$"):
        s.contrast_ci([X, [math.nan, 1.0]], [1.0, -1.0])


@pytest.mark.parametrize("direction,supported", [("greater", (0.5, 1.0)), ("less", (-1.0, -0.5))])
def test_decide_at_the_threshold_is_inconclusive(direction, supported) -> None:
    assert sv.decide(0.0, 1.0, direction, 0.0) == "inconclusive"
    assert sv.decide(-1.0, 0.0, direction, 0.0) == "inconclusive"
    assert sv.decide(*supported, direction) == "supported"  # default threshold 0
    assert sv.decide(*supported, direction, threshold=float(np.mean(supported))) == \
        "inconclusive"


@pytest.mark.filterwarnings("ignore:Mean of empty slice", "ignore:invalid value encountered")
def test_verdict_detail_and_defaults() -> None:
    v = sv.verdict("c", X, Y)
    mw = s.mann_whitney(X, Y)
    assert v.detail == (f"effect > 0; CI BCa; P(superiority) {mw.auc:.2f}, "
                        f"Mann-Whitney p {mw.p:.3g}")
    assert v.effect == pytest.approx(X.mean() - Y.mean())
    assert sv.verdict("c", X, Y, direction="less", threshold=-1.5).detail.startswith(
        "effect < -1.5; CI BCa;")
    one = sv.verdict("c", X)
    assert one.effect == pytest.approx(X.mean()) and one.detail == "effect > 0; CI BCa"
    few = sv.verdict("c", [1.0], X)
    assert few.detail.startswith("effect > 0; CI too few (a group has fewer than 2 seeds); "
                                 "P(superiority)")
    assert sv.verdict("c", [], X).n == (0, 5)  # no rank test on an empty group
    with pytest.raises(ValueError, match=r"^verdict needs at least one sample$"):
        sv.verdict("c")
    with pytest.raises(ValueError, match=r"^more than two samples need weights$"):
        sv.verdict("c", X, Y, X)
    assert sv.verdict("c", X, Y, X, Y, weights=(1, -1, 0, 0)).effect == pytest.approx(v.effect)


def test_verdict_table_is_exact_markdown() -> None:
    v = sv.Verdict("a | b", "supported", 1.0, 0.5, 1.5, (3, 4), "d")
    assert sv.verdict_table([v]) == (
        "| claim | verdict | effect | 95% CI | n | detail |\n"
        "|---|---|---|---|---|---|\n"
        "| a \\| b | supported | 1 | [0.5, 1.5] | 3/4 | d |\n")


def test_contrast_ci_defaults_are_9999_resamples_from_seed_0() -> None:
    """The default call equals the explicit `n_resamples=9999, rng=0` call, bit for bit."""
    explicit = s.contrast_ci([Z], [1.0], np.mean, 0.95, 9999, 0)
    assert s.contrast_ci([Z], [1.0]) == explicit
    assert s.contrast_ci([Z], [1.0], n_resamples=10000, rng=0) != explicit
    assert s.contrast_ci([Z], [1.0], n_resamples=9999, rng=1) != explicit


def test_diff_ci_and_verdict_pass_method_and_rng_on() -> None:
    """`diff_ci` forwards `method`; `verdict` forwards `rng` to the bootstrap."""
    ci = s.diff_ci(Z, Y, method="percentile", n_resamples=999)
    assert ci == s.contrast_ci([Z, Y], [1.0, -1.0], n_resamples=999, method="percentile")
    assert ci.method == "percentile"
    v = sv.verdict("c", Z, rng=5, n_resamples=999)
    ref = s.contrast_ci([Z], [1.0], n_resamples=999, rng=5)
    assert (v.ci_low, v.ci_high) == (ref.low, ref.high)
    assert (v.ci_low, v.ci_high) != s.contrast_ci([Z], [1.0], n_resamples=999, rng=0)[1:3]


def test_cumulative_successes_names_the_bad_shape() -> None:
    """A 1-d array is rejected with its shape in the message."""
    msg = r"^success must have shape \(seeds, episodes\), got \(3,\)$"
    with pytest.raises(ValueError, match=msg):
        s.cumulative_successes([1, 0, 1])


def test_wilson_interval_rejects_counts_outside_0_n() -> None:
    """Negative counts and counts above n raise the same message."""
    for k, n in [(-1, 5), ([2, -0.5], [4, 4]), (6, 5)]:
        with pytest.raises(ValueError, match=r"^successes must lie in \[0, n\]$"):
            s.wilson_interval(k, n)


def test_wilson_interval_n_zero_is_nan_without_warnings() -> None:
    """n == 0 gives NaN bounds silently (0/0 and x/0 are suppressed)."""
    import warnings
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        lo, hi = s.wilson_interval([0, 1], [0, 2])
    assert np.isnan(lo[0]) and np.isnan(hi[0])
    assert np.isfinite(lo[1]) and np.isfinite(hi[1])


def test_wilson_interval_bounds_are_clipped_to_0_1_at_k_0_and_k_n() -> None:
    """At k = 0 and k = n rounding would leave the bounds just outside [0, 1]: they are clipped."""
    n = np.arange(1, 101)
    lo0, hi0 = s.wilson_interval(np.zeros_like(n), n)
    lon, hin = s.wilson_interval(n, n)
    assert np.all(lo0 >= 0.0) and np.all(hin <= 1.0)
    assert np.all(hi0 > 0) and np.all(lon < 1)
    for k, m in [(0, 27), (16, 16)]:
        ref = st.binomtest(k, m).proportion_ci(0.95, method="wilson")
        got = s.wilson_interval(k, m)
        assert float(got[0]) == pytest.approx(max(ref.low, 0.0), abs=1e-15)
        assert float(got[1]) == pytest.approx(min(ref.high, 1.0), abs=1e-15)


def test_wilson_interval_large_int_n_does_not_overflow() -> None:
    """Integer n above sqrt(int64 max / 4) still matches scipy (n is cast to float first)."""
    n = 3_000_000_000
    for k in (0, 1_000_000_000):  # at k = 0 the half width is z / (2 n) alone
        ref = st.binomtest(k, n).proportion_ci(0.95, method="wilson")
        lo, hi = s.wilson_interval(np.int64(k), np.int64(n))
        assert float(lo) == pytest.approx(ref.low, rel=1e-9, abs=1e-18)
        assert float(hi) == pytest.approx(ref.high, rel=1e-9)
