"""The studies' paired tests over seeds, and the agreement of validation with test."""

from __future__ import annotations

import numpy as np
import pandas as pd
from scipy import stats

LEVEL = 0.05  # the paired t-test's level


def paired(a: pd.Series, b: pd.Series) -> tuple[float, float, str]:
    """Mean of a - b over the seeds both have, its standard error, and the verdict of the paired
    t-test: ``lower`` (a below b), ``higher`` or ``no difference``."""
    d = (a - b).dropna()
    n = len(d)
    if n < 2:
        return float(d.mean()) if n else float("nan"), float("nan"), "no difference"
    mean, se = float(d.mean()), float(d.std(ddof=1) / np.sqrt(n))
    if se == 0.0:
        return mean, se, "no difference" if mean == 0.0 else ("lower" if mean < 0 else "higher")
    p = 2 * stats.t.sf(abs(mean) / se, n - 1)
    return mean, se, "no difference" if p >= LEVEL else ("lower" if mean < 0 else "higher")


def val_test_agreement(rows: pd.DataFrame, by: str = "gamma") -> tuple[float, int]:
    """Spearman's rank correlation across ``by`` between the mean validation loss and the mean
    test loss of ``rows`` (NaN with fewer than three values of ``by``), and how many there are."""
    g = rows.groupby(by)[["val_mse", "test_mse"]].mean()
    if len(g) < 3:
        return float("nan"), len(g)
    return float(stats.spearmanr(g.val_mse, g.test_mse)[0]), len(g)
