"""The studies' paired tests over seeds."""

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
