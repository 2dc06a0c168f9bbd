"""The statistics of section 6.2: best-of-trials, Clopper-Pearson, bootstrap, eqs 6.2-6.3."""
import numpy as np
import pytest
from scipy import stats

from nabi_study.core.statistics import (best_cot_per_design, bootstrap_mean_ci, clopper_pearson,
                                        summarise)


def test_clopper_pearson_known_values():
    # 88 of 100, the dissertation's share: exact 80.0-93.6 % (it prints 79.6-93.9 %)
    low, high = clopper_pearson(88, 100)
    assert low == pytest.approx(0.7997, abs=2e-4)
    assert high == pytest.approx(0.9364, abs=2e-4)
    # the same as scipy's exact binomial interval, and the edges
    ref = stats.binomtest(13, 40).proportion_ci(confidence_level=0.95, method="exact")
    assert clopper_pearson(13, 40) == pytest.approx((ref.low, ref.high))
    assert clopper_pearson(0, 10)[0] == 0.0 and clopper_pearson(10, 10)[1] == 1.0
    with pytest.raises(ValueError):
        clopper_pearson(3, 2)


def test_bootstrap_interval_covers_the_mean_and_shrinks_with_n():
    rng = np.random.default_rng(0)
    small = rng.normal(0.9, 0.4, 25)
    large = rng.normal(0.9, 0.4, 400)
    lo_s, hi_s = bootstrap_mean_ci(small, np.random.default_rng(1))
    lo_l, hi_l = bootstrap_mean_ci(large, np.random.default_rng(1))
    assert lo_s < small.mean() < hi_s and lo_l < large.mean() < hi_l
    assert (hi_l - lo_l) < 0.5 * (hi_s - lo_s)
    # near the normal-theory interval for the large sample
    half = 1.96 * large.std(ddof=1) / np.sqrt(large.size)
    assert (hi_l - lo_l) / 2 == pytest.approx(half, rel=0.1)


def record(design, approach, trial, cot, converged=True):
    return {"design_index": design, "approach": approach, "trial": trial,
            "converged": converged, "cot": cot if converged else None}


def test_best_of_converged_trials_and_the_two_questions():
    records = [
        record(0, "TO", 0, 0.50), record(0, "TO", 1, 0.40), record(0, "TO", 2, 0.10, False),
        record(0, "SR", 0, 1.00), record(0, "SR", 1, 0.90),
        record(1, "TO", 0, 0.20), record(1, "SR", 0, 0.25),
        record(2, "TO", 0, 0.30), record(2, "SR", 0, 0.45),  # exactly 1.5 x: counts (H(0) = 1)
        record(3, "TO", 0, 0.30), record(3, "SR", 0, 0.30, False),  # no SR: not compared
    ]
    best = best_cot_per_design(records)
    assert best[0] == {"TO": 0.40, "SR": 0.90}
    assert best[3] == {"TO": 0.30}
    s = summarise(records, seed=0)
    assert s.designs_compared == 3 and s.designs_without_both == 1
    assert s.trials["TO"] == {"converged": 5, "total": 6}
    assert s.trials["SR"] == {"converged": 4, "total": 5}
    assert s.share_at_least_50_percent == pytest.approx(2 / 3)
    increases = np.array([0.90 / 0.40 - 1, 0.25 / 0.20 - 1, 0.45 / 0.30 - 1])
    assert s.mean_increase == pytest.approx(increases.mean())
    assert s.mean_difference == pytest.approx(np.mean([0.50, 0.05, 0.15]))
    assert s.mean_increase_ci[0] <= s.mean_increase <= s.mean_increase_ci[1]
    assert s.share_ci == pytest.approx(clopper_pearson(2, 3))


def test_no_comparable_design_gives_no_numbers():
    s = summarise([record(0, "TO", 0, 0.3), record(0, "SR", 0, None, False)])
    assert s.designs_compared == 0 and s.share_at_least_50_percent is None
