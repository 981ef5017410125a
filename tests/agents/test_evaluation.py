"""Paired statistics: t-interval against scipy, delta-method interval by coverage simulation."""

from __future__ import annotations

import numpy as np
import pytest
from scipy import stats

from agents.evaluation import mean_ci, paired_evaluation, ratio_ci_bootstrap, ratio_ci_delta


def test_mean_ci_matches_scipy():
    x = np.random.default_rng(0).normal(1.0, 2.0, size=37)
    m, lo, hi = mean_ci(x)
    ci = stats.ttest_1samp(x, 0.0).confidence_interval(0.95)
    assert m == pytest.approx(x.mean())
    assert lo == pytest.approx(ci.low, rel=1e-12) and hi == pytest.approx(ci.high, rel=1e-12)


def test_paired_fields_and_paired_interval():
    rng = np.random.default_rng(1)
    eqc = 100 + rng.normal(0, 10, 50)
    br = eqc - rng.exponential(2.0, 50)
    dev = eqc - 0.5 * (eqc - br) + rng.normal(0, 0.1, 50)
    ev = paired_evaluation(dev, eqc, br, label="x", rng=np.random.default_rng(2))
    np.testing.assert_allclose(ev.gain, eqc - dev)
    np.testing.assert_allclose(ev.exact_gain, eqc - br)
    ci = stats.ttest_rel(eqc, dev).confidence_interval(0.95)  # paired t-interval, scipy
    assert ev.gain_ci_low == pytest.approx(ci.low, rel=1e-10)
    assert ev.gain_ci_high == pytest.approx(ci.high, rel=1e-10)
    assert ev.recovery == pytest.approx((eqc - dev).mean() / (eqc - br).mean())
    assert ev.recovery_ci_low < ev.recovery < ev.recovery_ci_high
    assert ev.recovery_boot_low < ev.recovery < ev.recovery_boot_high
    s = ev.summary()
    for key in ("n_episodes", "gain_mean", "gain_ci_low", "gain_ci_high", "exact_gain_mean", "recovery",
                "recovery_ci_low", "recovery_ci_high", "deviator_cost_mean", "equilibrium_cost_mean",
                "best_response_cost_mean"):
        assert key in s and np.isfinite(s[key])
    with pytest.raises(ValueError, match="equal shapes"):
        paired_evaluation(dev[:3], eqc, br)


def test_ratio_delta_interval_coverage():
    """The delta-method interval of a ratio of paired means covers the true ratio ≈ 95 % of the time."""
    rng = np.random.default_rng(5)
    true_R, E, trials = 0.6, 200, 400
    hits = 0
    boot_hits = 0
    for t in range(trials):
        exact = rng.exponential(1.0, E)  # mean 1
        gain = true_R * exact + rng.normal(0, 0.3, E)
        _, lo, hi = ratio_ci_delta(gain, exact)
        hits += lo <= true_R <= hi
        if t < 100:
            _, blo, bhi = ratio_ci_bootstrap(gain, exact, rng, n_boot=400)
            boot_hits += blo <= true_R <= bhi
    assert 0.91 <= hits / trials <= 0.985
    assert 0.85 <= boot_hits / 100 <= 1.0
