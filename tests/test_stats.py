"""The studies' statistics: Holm's correction, the counts a REPORT prints, exact rank
correlations at small n, and the leave-one-system-out range."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from bench.studies import stats as S


def test_holm_adjusts_step_down_and_leaves_missing_tests_out() -> None:
    adjusted = S.holm([0.01, 0.04, 0.03, np.nan, 0.5])
    np.testing.assert_allclose(adjusted, [0.04, 0.09, 0.09, np.nan, 0.5])  # 4 tests, not 5
    assert np.isnan(S.holm([np.nan])).all() and len(S.holm([])) == 0
    assert S.holm([0.3, 0.6]).tolist() == [0.6, 0.6]  # monotone, capped at 1


def test_holm_keeps_a_family_s_false_positives_at_the_level() -> None:
    """Under the null (20 cells of 5 seeds each, no real difference), the chance that a family
    counts at least one cell lower or higher stays at most the level with Holm, and is far above
    it without."""
    rng = np.random.default_rng(0)
    seeds = pd.Index(range(5), name="seed")
    any_raw = any_holm = 0
    trials = 400
    for _ in range(trials):
        tests = [S.paired_test(pd.Series(rng.standard_normal(5), seeds), pd.Series(rng.standard_normal(5), seeds))
                 for _ in range(20)]
        corrected, raw = S.family_verdicts(tests)
        any_holm += any(v != "no difference" for v in corrected)
        any_raw += any(v != "no difference" for v in raw)
    assert any_holm / trials <= S.LEVEL + 0.03
    assert any_raw / trials > 0.4  # 1 - 0.95^20 = 0.64 expected


def test_counts_say_the_corrected_and_the_uncorrected_numbers() -> None:
    seeds = pd.Index(range(5))
    base = pd.Series(np.ones(5), seeds)
    clear = [S.paired_test(base - 0.5 - 0.01 * np.arange(5), base) for _ in range(3)]  # far below, tiny spread
    weak = [S.paired_test(base + pd.Series(d, seeds), base)  # p 0.034 and 0.045 alone
            for d in ([0.3, 0.02, 0.4, 0.1, 0.35], [0.2, 0.05, 0.5, 0.1, 0.3])]
    assert all(t.p < S.LEVEL for t in weak)
    assert S.counts(clear + weak) == "3 / 2 / 0 (uncorrected 3 / 0 / 2)"  # Holm: 2 x 0.034 > 0.05
    assert S.counts(clear) == "3 / 0 / 0"  # no correction changes it: one number
    assert S.paired_test(base, base).verdict() == "no difference"
    assert S.paired_test(base + 1, base).verdict() == "higher"  # the same difference on every seed


def test_a_rank_correlation_over_few_points_has_its_exact_p_value() -> None:
    rho, p = S.rank_correlation([1, 2, 3, 4, 5], [1.1, 2.0, 2.5, 5.0, 4.0])
    assert rho == pytest.approx(0.9) and p == pytest.approx(10 / 120)  # 10 of the 120 orderings reach |rho| >= 0.9
    rho, p = S.rank_correlation([1, 2, 3, 4], [1, 2, 3, 4])
    assert rho == pytest.approx(1.0) and p == pytest.approx(2 / 24)  # never 0 at four points
    assert np.isnan(S.rank_correlation([1, 2], [2, 1])[1])
    x = np.arange(30.0)
    assert S.rank_correlation(x, x ** 2)[1] < 1e-10  # above EXACT_N: scipy's approximation


def test_the_leave_one_system_out_range_shows_what_one_system_carries() -> None:
    values = pd.Series([0.1, 0.1, 0.1, 0.1, 0.9, 0.9])
    systems = pd.Series(["a", "a", "b", "b", "c", "c"])
    lo, hi = S.loso_range(values, systems)
    assert lo == pytest.approx(0.1) and hi == pytest.approx(0.5)
    assert np.isnan(S.loso_range(values, pd.Series(["a"] * 6))[0])
