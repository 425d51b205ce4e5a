"""The studies' statistics: paired tests over seeds, their counts corrected for how many tests
a table runs (Holm), rank correlations with exact p-values at small n, and the agreement of
validation with test.

Choices, documented in ``docs/statistics.md``: a difference between two observers on the same
seeds is judged by the two-sided paired t-test (exact when the paired differences are normal; a
sign-flip permutation test over 5 seeds cannot go below p = 1/16, so it could never find a
difference at 5 %). A table or line that counts cells lower / same / higher runs one test per
cell: its counts are decided on Holm-adjusted p-values over that family (the uncorrected counts
beside them). A rank correlation over n <= 10 points gets the exact permutation p-value (every
ordering of one side), not the t-approximation.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import pandas as pd
from scipy import stats

LEVEL = 0.05  # every test's level
EXACT_N = 10  # up to this many points a rank correlation's p-value is exact (n! orderings)


@dataclass(frozen=True)
class Paired:
    """A paired comparison of a - b over the seeds both have: the mean difference, its standard
    error, the two-sided paired t-test's p-value (NaN under two seeds) and the number of seeds."""

    mean: float
    se: float
    p: float
    n: int

    def verdict(self, p: float | None = None) -> str:
        """``lower`` (a below b), ``higher`` or ``no difference`` at :data:`LEVEL`, by ``p``
        (default this test's own; give a Holm-adjusted one for a family)."""
        p = self.p if p is None else p
        return "no difference" if not p < LEVEL else ("lower" if self.mean < 0 else "higher")


def paired_test(a: pd.Series, b: pd.Series) -> Paired:
    """:class:`Paired` of ``a - b`` over their common index (the seeds)."""
    d = (a - b).dropna()
    n = len(d)
    if n < 2:
        return Paired(float(d.mean()) if n else float("nan"), float("nan"), float("nan"), n)
    mean, se = float(d.mean()), float(d.std(ddof=1) / np.sqrt(n))
    if se == 0.0:  # every seed differs by the same amount: certain, unless by nothing
        return Paired(mean, se, 1.0 if mean == 0.0 else 0.0, n)
    return Paired(mean, se, float(2 * stats.t.sf(abs(mean) / se, n - 1)), n)


def paired(a: pd.Series, b: pd.Series) -> tuple[float, float, str]:
    """Mean of a - b over the seeds both have, its standard error, and the verdict of the paired
    t-test alone (uncorrected): ``lower`` (a below b), ``higher`` or ``no difference``."""
    t = paired_test(a, b)
    return t.mean, t.se, t.verdict()


def holm(p: Sequence[float]) -> np.ndarray:
    """Holm's step-down adjusted p-values of a family of tests (NaN stays NaN and is not counted
    as a test): the k-th smallest of m p-values times m - k + 1, made monotone, capped at 1."""
    p = np.asarray(p, dtype=float)
    out = np.full(p.shape, np.nan)
    ok = np.flatnonzero(~np.isnan(p))
    m = len(ok)
    if m == 0:
        return out
    order = ok[np.argsort(p[ok], kind="stable")]
    adjusted = np.maximum.accumulate(np.minimum(1.0, (m - np.arange(m)) * p[order]))
    out[order] = adjusted
    return out


def family_verdicts(tests: Sequence[Paired]) -> tuple[list[str], list[str]]:
    """Each test's verdict after Holm's correction over ``tests`` (one family), and uncorrected."""
    adjusted = holm([t.p for t in tests])
    return [t.verdict(q) for t, q in zip(tests, adjusted)], [t.verdict() for t in tests]


def _counts(verdicts: Sequence[str]) -> str:
    return " / ".join(str(sum(v == k for v in verdicts)) for k in ("lower", "no difference", "higher"))


def counts(tests: Sequence[Paired]) -> str:
    """``lower / same / higher`` counts of a family after Holm, with the uncorrected counts
    beside them when they differ: ``3 / 8 / 3 (uncorrected 10 / 4 / 0)``."""
    corrected, raw = family_verdicts(tests)
    text = _counts(corrected)
    return text if corrected == raw else f"{text} (uncorrected {_counts(raw)})"


def rank_correlation(x: Sequence[float], y: Sequence[float]) -> tuple[float, float]:
    """Spearman's rho of ``x`` and ``y`` and its two-sided p-value: exact over every ordering of
    ``y`` when there are at most :data:`EXACT_N` points (``scipy.stats.permutation_test``),
    scipy's t-approximation above. NaN under three points."""
    x, y = np.asarray(x, dtype=float), np.asarray(y, dtype=float)
    if len(x) < 3:
        return float("nan"), float("nan")
    rho = float(stats.spearmanr(x, y)[0])
    if len(x) > EXACT_N:
        return rho, float(stats.spearmanr(x, y)[1])
    if not np.isfinite(rho):
        return rho, float("nan")
    rx = stats.rankdata(x) - (len(x) + 1) / 2.0

    def spearman(yy: np.ndarray, axis: int = -1) -> np.ndarray:  # every ordering at once (n! of them)
        ry = stats.rankdata(yy, axis=axis)
        ry = ry - ry.mean(axis=axis, keepdims=True)
        return (rx * ry).sum(axis) / np.sqrt((rx * rx).sum() * (ry * ry).sum(axis))

    res = stats.permutation_test((y,), spearman, permutation_type="pairings", alternative="two-sided",
                                 n_resamples=np.inf, vectorized=True)
    return rho, float(res.pvalue)


def val_test_agreement(rows: pd.DataFrame, by: str = "gamma") -> tuple[float, float, int]:
    """Spearman's rank correlation across ``by`` between the mean validation loss and the mean
    test loss of ``rows``, its p-value (:func:`rank_correlation`; NaN with fewer than three
    values of ``by``), and how many values there are."""
    g = rows.groupby(by)[["val_mse", "test_mse"]].mean()
    rho, p = rank_correlation(g.val_mse.to_numpy(), g.test_mse.to_numpy())
    return rho, p, len(g)


def loso_range(values: pd.Series, systems: pd.Series) -> tuple[float, float]:
    """The range of the mean of ``values`` with each system left out in turn (leave-one-system-
    out): how much one system carries a mean over systems. NaN under two systems."""
    names = sorted(set(systems))
    if len(names) < 2:
        return float("nan"), float("nan")
    means = [float(values[systems != s].mean()) for s in names]
    return min(means), max(means)
