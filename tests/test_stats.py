"""Statistics on data with known answers; the verdict rule's directions and symmetry."""

from __future__ import annotations

import math

import numpy as np
import pytest

from pegexplore.stats import estimates, verdicts

N = 1999  # resamples: enough for stable intervals, fast


def test_mean_sem_known_values():
    mean, sem = estimates.mean_sem([[0.0, 2.0, 4.0], [2.0, 4.0, 4.0]])
    np.testing.assert_allclose(mean, [1.0, 3.0, 4.0])
    np.testing.assert_allclose(sem, [1.0, 1.0, 0.0])  # std(ddof=1) = sqrt(2), / sqrt(2)
    mean1, sem1 = estimates.mean_sem([[1.0, 2.0]])
    np.testing.assert_array_equal(mean1, [1.0, 2.0])
    assert np.isnan(sem1).all()
    with pytest.raises(ValueError, match="shape"):
        estimates.mean_sem([1.0, 2.0])
    with pytest.raises(ValueError, match="NaN"):
        estimates.mean_sem([[1.0, math.nan]])


def test_cumulative_successes():
    c = estimates.cumulative_successes([[0, 1, 1, 0], [True, False, False, True]])
    np.testing.assert_array_equal(c, [[0, 1, 2, 2], [1, 1, 1, 2]])
    with pytest.raises(ValueError, match="0/1"):
        estimates.cumulative_successes([[0, 2]])


def test_iqm_known_values_and_axis():
    assert estimates.iqm(np.arange(1, 9)) == pytest.approx(4.5)  # mean of 3, 4, 5, 6
    assert estimates.iqm([1, 2, 3, 4, 5, 6, 7, 1000]) == pytest.approx(4.5)  # robust to outliers
    np.testing.assert_allclose(estimates.iqm(np.arange(16).reshape(2, 8), axis=-1), [3.5, 11.5])


def test_bootstrap_ci_covers_true_mean_and_is_deterministic():
    x = np.random.default_rng(42).normal(3.0, 1.0, 40)
    ci = estimates.bootstrap_ci(x, n_resamples=N, rng=0)
    assert ci.low < 3.0 < ci.high and ci.low < ci.estimate < ci.high
    assert ci.estimate == pytest.approx(x.mean()) and ci.method == "BCa"
    assert estimates.bootstrap_ci(x, n_resamples=N, rng=0) == ci
    assert estimates.bootstrap_ci(x, n_resamples=N, rng=1) != ci
    assert estimates.bootstrap_ci(x, n_resamples=N, rng=np.random.default_rng(5)) == \
        estimates.bootstrap_ci(x, n_resamples=N, rng=np.random.default_rng(5))
    pct = estimates.bootstrap_ci(x, n_resamples=N, rng=0, method="percentile")
    assert pct.method == "percentile" and pct.low < 3.0 < pct.high
    wider = estimates.bootstrap_ci(x, confidence=0.99, n_resamples=N, rng=0)
    assert wider.low < ci.low and wider.high > ci.high


def test_bootstrap_ci_coverage_over_many_samples():
    """About 95% of intervals contain the true mean (percentile, n = 30, 200 repetitions)."""
    rng = np.random.default_rng(0)
    hits = sum(
        (ci := estimates.bootstrap_ci(rng.normal(0.0, 1.0, 30), n_resamples=499, rng=k,
                                  method="percentile")).low < 0.0 < ci.high
        for k in range(200)
    )
    assert 0.88 <= hits / 200 <= 0.99


def test_bootstrap_ci_edge_cases():
    assert estimates.bootstrap_ci([2.0, 2.0, 2.0]) == estimates.CI(2.0, 2.0, 2.0, "degenerate")
    one = estimates.bootstrap_ci([5.0])
    assert one.estimate == 5.0 and math.isnan(one.low) and one.method == "too few"
    with pytest.raises(ValueError, match="NaN"):
        estimates.bootstrap_ci([1.0, math.inf])


def test_diff_ci_sign_and_contrast():
    rng = np.random.default_rng(1)
    a, b = rng.normal(2.0, 1.0, 10), rng.normal(0.0, 1.0, 10)
    d = estimates.diff_ci(a, b, n_resamples=N)
    assert d.estimate == pytest.approx(a.mean() - b.mean()) and d.low > 0
    r = estimates.diff_ci(b, a, n_resamples=N)
    assert r.high < 0
    c = estimates.contrast_ci([a, b, b, b], [1, -1, -1, 1], n_resamples=N)
    assert c.estimate == pytest.approx(a.mean() - b.mean())
    with pytest.raises(ValueError, match="weights"):
        estimates.contrast_ci([a, b], [1.0])


def test_mann_whitney_and_effect_sizes():
    mw = estimates.mann_whitney([5, 6, 7, 8], [1, 2, 3, 4])
    assert mw.auc == 1.0 and mw.u == 16 and mw.p < 0.05
    assert estimates.mann_whitney([1, 2, 3, 4], [5, 6, 7, 8]).auc == 0.0
    a, b = [1, 2, 2, 3], [2, 2, 3, 3]
    assert estimates.probability_of_superiority(a, b) == \
        pytest.approx(estimates.mann_whitney(a, b).auc)
    assert estimates.probability_of_superiority([1, 2], [2]) == pytest.approx(0.25)
    assert estimates.cohens_d([1, 2, 3], [0, 1, 2]) == pytest.approx(1.0)
    assert math.isnan(estimates.cohens_d([1], [0, 1]))


@pytest.mark.parametrize(("low", "high", "direction", "threshold", "expected"), [
    (0.5, 2.0, "greater", 0.0, "supported"),
    (-2.0, -0.5, "greater", 0.0, "not supported"),
    (-0.5, 2.0, "greater", 0.0, "inconclusive"),
    (-2.0, -0.5, "less", 0.0, "supported"),
    (0.5, 2.0, "less", 0.0, "not supported"),
    (-0.4, 0.3, "greater", -0.5, "supported"),  # non-inferiority: effect > -margin
    (1100.0, 1100.0, "less", 1200.0, "supported"),  # an exact value, e.g. C11's steps
    (math.nan, 1.0, "greater", 0.0, "inconclusive"),
])
def test_decide_rule(low, high, direction, threshold, expected):
    assert verdicts.decide(low, high, direction, threshold) == expected
    flipped = {"supported": "not supported", "not supported": "supported"}
    other = "less" if direction == "greater" else "greater"
    assert verdicts.decide(low, high, other, threshold) == flipped.get(expected, expected)


def test_decide_rejects_unknown_direction():
    with pytest.raises(ValueError, match="direction"):
        verdicts.decide(0.0, 1.0, "bigger")


def test_verdict_directions():
    rng = np.random.default_rng(2)
    ours, base = rng.normal(10.0, 2.0, 10), rng.normal(5.0, 2.0, 10)
    v = verdicts.verdict("C1: ours > qnet", ours, base, n_resamples=N)
    assert v.verdict == "supported" and v.n == (10, 10) and v.ci_low > 0
    assert v.effect == pytest.approx(ours.mean() - base.mean())
    assert "P(superiority)" in v.detail and "BCa" in v.detail
    assert verdicts.verdict("reversed", base, ours, n_resamples=N).verdict == "not supported"
    assert verdicts.verdict("less", ours, base, direction="less",
                         n_resamples=N).verdict == "not supported"
    same = verdicts.verdict("no difference", ours, ours.copy(), n_resamples=N)
    assert same.verdict == "inconclusive" and same.ci_low < 0 < same.ci_high
    few = verdicts.verdict("one seed", [1.0], [0.0])
    assert few.verdict == "inconclusive" and "fewer than 2" in few.detail


def test_verdict_one_sample_and_contrast():
    rng = np.random.default_rng(3)
    bc = rng.uniform(0.0, 0.1, 10)  # success ratios of behaviour cloning (C8: "fails")
    assert verdicts.verdict("C8", bc, direction="less", threshold=0.5,
                         n_resamples=N).verdict == "supported"
    fd_b, sc_b, fd_a, sc_a = (rng.normal(m, 0.5, 10) for m in (8.0, 1.0, 5.0, 3.0))
    v = verdicts.verdict("C6", fd_b, sc_b, fd_a, sc_a, weights=(1, -1, -1, 1), n_resamples=N)
    assert v.verdict == "supported" and v.effect == pytest.approx(
        fd_b.mean() - sc_b.mean() - fd_a.mean() + sc_a.mean())
    with pytest.raises(ValueError, match="weights"):
        verdicts.verdict("C6", fd_b, sc_b, fd_a)


def test_verdict_table_markdown():
    v = verdicts.verdict("C1 | task A", [3.0, 4.0, 5.0], [1.0, 2.0, 1.5], n_resamples=N)
    table = verdicts.verdict_table([v, v])
    lines = table.strip().splitlines()
    assert len(lines) == 4 and lines[0].startswith("| claim | verdict |")
    assert "C1 \\| task A" in lines[2] and "3/3" in lines[2]


def test_wilson_interval_matches_scipy_and_handles_no_trials():
    from scipy.stats import binomtest

    k, n = np.array([0, 3, 10, 1, 7]), np.array([10, 10, 10, 3, 9])
    low, high = estimates.wilson_interval(k, n)
    for i in range(len(k)):
        ci = binomtest(int(k[i]), int(n[i])).proportion_ci(0.95, method="wilson")
        assert (low[i], high[i]) == pytest.approx((ci.low, ci.high))
    lo0, hi0 = estimates.wilson_interval(0, 0)
    assert math.isnan(lo0) and math.isnan(hi0)
    with pytest.raises(ValueError, match="successes"):
        estimates.wilson_interval(4, 3)
