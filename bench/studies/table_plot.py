"""Figures from any results table: a metric against a swept key, one line per method and per
other setting that varies, the mean over seeds with a band from the lowest to the highest seed.

``python -m bench.plot RESULTS_DIR`` (or ``kkl-bench plot``) draws it for a user's own sweep;
``--paper`` draws the paper's figures from a study folder instead (:mod:`bench.studies.plot`).
"""

from __future__ import annotations

import difflib
from pathlib import Path

import pandas as pd

from bench.store.results import COLUMNS, PER_STATE_PREFIX, TRIVIAL_PREFIX, is_setting_column

# The columns a sweep varies (besides the setting columns, ``train.lr`` and the like).
SWEPT = ["system", "method", "gamma", "weight", "noise", "test_noise", "experiment", "hidden", "optimizer",
         "epochs", "n_z"]
# The columns a figure may show on its y axis.
METRICS = ["test_rmse", "test_mse", "val_mse", "train_mse", "gen_mse", "lip_sdp", "lip_exact", "lip_lower",
           "lip_pon", "bound", "bound_corrected", "lip_T", "h2_norm", "fit_seconds", "lip_seconds"]


class PlotError(ValueError):
    """A table or a choice of columns that cannot be drawn (one line)."""


def settings(df: pd.DataFrame) -> list[str]:
    """The setting columns of a table that vary among its rows (seed aside)."""
    keys = [c for c in df.columns if c in SWEPT or (is_setting_column(c) and not c.startswith(
        (PER_STATE_PREFIX, TRIVIAL_PREFIX)))]
    return [c for c in keys if df[c].astype(str).nunique(dropna=False) > 1]


def default_x(df: pd.DataFrame) -> str:
    """The numeric setting that takes the most values (ties: the first in the table's order)."""
    numeric = [c for c in settings(df) if pd.api.types.is_numeric_dtype(df[c])]
    if not numeric:
        raise PlotError("no numeric setting varies among the ok rows; pass --x KEY")
    return max(numeric, key=lambda c: df[c].nunique())


def _check_column(df: pd.DataFrame, key: str, flag: str, choices: list[str]) -> None:
    if key not in df.columns or not pd.api.types.is_numeric_dtype(df[key]) or df[key].notna().sum() == 0:
        close = difflib.get_close_matches(key, choices, n=3)
        hint = f"; did you mean {', '.join(close)}?" if close else ""
        raise PlotError(f"{flag} {key}: not a numeric column with values in this table{hint} "
                        f"(allowed: {', '.join(choices)})")


def spans_a_decade(values: pd.Series) -> bool:
    """Whether an axis of these values is drawn logarithmic: all positive, spanning a factor 10."""
    v = values.dropna().to_numpy(float)
    return len(v) > 0 and bool((v > 0).all()) and v.max() >= 10 * v.min()


def select(df: pd.DataFrame, where: list[str]) -> pd.DataFrame:
    """The rows whose columns equal every ``KEY=VALUE`` of ``where`` (compared as text)."""
    for cond in where:
        key, sep, value = cond.partition("=")
        if not sep or key not in df.columns:
            close = difflib.get_close_matches(key, list(df.columns), n=3)
            hint = f"; did you mean {', '.join(close)}?" if close else ""
            raise PlotError(f"--where {cond}: must be KEY=VALUE with KEY a column of the table{hint}")
        text = df[key].astype(str)
        numeric = pd.to_numeric(df[key], errors="coerce")
        try:
            df = df[(text == value) | (numeric == float(value))]
        except ValueError:
            df = df[text == value]
    return df


def plot_table(df: pd.DataFrame, out_dir: Path, metric: str = "test_rmse", x: str | None = None) -> list[Path]:
    """Draw ``metric`` against ``x`` (default :func:`default_x`) for the ok rows of ``df``: one
    line per combination of the other varying settings (method first), the mean over the
    rest (seeds) with a min–max band; log axes where the values span a decade. Returns the PNG
    and PDF paths (``fig_METRIC_vs_X``)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from bench.studies.plot import band, save_figure

    ok = df[df.status == "ok"]
    if ok.empty:
        raise PlotError(f"no ok rows to plot ({len(df)} rows, none ok)")
    metrics = [c for c in METRICS if c in ok.columns and ok[c].notna().any()]
    _check_column(ok, metric, "--metric", metrics)
    x = x or default_x(ok)
    _check_column(ok, x, "--x", [c for c in settings(ok) if pd.api.types.is_numeric_dtype(ok[c])])
    ok = ok[ok[x].notna() & ok[metric].notna()]
    lines = [c for c in settings(ok) if c != x]
    lines = sorted(lines, key=lambda c: (c != "method", lines.index(c)))
    fig, ax = plt.subplots(figsize=(6.4, 4.2))
    groups = ok.groupby(lines, dropna=False, sort=True) if lines else [((), ok)]
    for values, part in groups:
        values = values if isinstance(values, tuple) else (values,)
        label = ", ".join(f"{k}={v}" if k != "method" else str(v) for k, v in zip(lines, values)) or metric
        band(ax, part.sort_values(x), x, metric, label=literal(label), ms=3)
    if spans_a_decade(ok[x]):
        ax.set_xscale("log")
    if spans_a_decade(ok[metric]):
        ax.set_yscale("log")
    ax.set_xlabel(x)
    ax.set_ylabel(metric)
    systems = ", ".join(sorted(ok.system.astype(str).unique()))
    ax.set_title(literal(f"{metric} against {x} ({systems}; mean over seeds, band min–max)"), fontsize=9)
    n_lines = len(ax.get_lines())
    if n_lines > 1:  # beside the axes, in as many columns as it takes
        ax.legend(fontsize=6 if n_lines > 12 else 7, frameon=False, loc="upper left", bbox_to_anchor=(1.01, 1.0),
                  ncol=1 + (n_lines - 1) // 30)
    ax.grid(alpha=0.3)
    out_dir.mkdir(parents=True, exist_ok=True)
    return save_figure(fig, out_dir, f"fig_{metric}_vs_{x}".replace(".", "_"))


def literal(text: str) -> str:
    """A table's text as matplotlib prints it: ``$`` escaped, so no name is read as mathtext."""
    return text.replace("$", r"\$")


EPILOG = """examples:
  python -m bench.plot outputs                          # test_rmse against the key that varies most
  python -m bench.plot outputs --metric lip_sdp --x gamma --out figures
  python -m bench.plot results/designs --where experiment=designs --where noise=1
  python -m bench.plot results/paper --paper            # the paper's figures from its tables

docs: docs/studies/paper.md (the paper's figures), docs/results-table.md (the columns)
"""


__all__ = ["COLUMNS", "PlotError", "default_x", "plot_table", "select", "settings", "spans_a_decade"]
