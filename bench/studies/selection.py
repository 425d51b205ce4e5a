"""What the studies' reports share: a design chosen on validation only, and a mean ± spread."""

from __future__ import annotations

from collections.abc import Callable, Iterable

import pandas as pd


def by_validation(d: pd.DataFrame, designs: Iterable[str],
                  chosen: Callable[[pd.DataFrame, str], tuple[str, pd.DataFrame]]) -> tuple[str, pd.DataFrame] | None:
    """Of ``designs`` (each's rows in ``d`` as ``chosen(d, design)`` gives them, with its label),
    the one of lowest mean validation loss; None where none has a validation loss."""
    best = None
    for design in designs:
        label, e = chosen(d, design)
        if len(e) and e.val_mse.notna().any() and (best is None or e.val_mse.mean() < best[2]):
            best = (label, e, float(e.val_mse.mean()))
    return None if best is None else best[:2]


def mean_spread(s: pd.Series) -> str:
    """``mean ± spread`` (the population standard deviation) of a cell's values over its seeds."""
    return f"{s.mean():.3g} ± {s.std(ddof=0):.2g}"
