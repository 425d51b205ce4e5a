"""The tidy results table: one row per run in ``${results_dir}/runs.csv``.

Appends are atomic and serialized: under an exclusive ``fcntl`` lock the table is read, the row
added and the whole file written to a temporary name and renamed over the old one, so parallel
jobs never interleave and a job killed at any moment leaves a table that parses.
"""

from __future__ import annotations

import csv
import fcntl
import io
import os
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import pandas as pd

# The contract of DESIGN.md, in order; then the columns this suite adds.
CONTRACT_COLUMNS = [
    "run_id", "status", "system", "method", "gamma", "weight", "noise", "test_noise", "seed",
    "n_params", "train_mse", "val_mse", "test_rmse", "lip_pon", "lip_sdp", "lip_lower",
    "h2_norm", "lip_T", "bound", "fit_seconds", "lip_seconds", "run_dir",
]
EXTRA_COLUMNS = [
    "experiment", "hidden", "optimizer", "epochs", "n_z", "trivial_rmse", "test_mse", "gen_mse",
    "lip_D", "lip_eps", "sdp_method", "code_version", "torch_version", "created",
]
COLUMNS = CONTRACT_COLUMNS + EXTRA_COLUMNS

FLOAT_COLUMNS = [
    "gamma", "weight", "noise", "test_noise", "train_mse", "val_mse", "test_rmse", "lip_pon",
    "lip_sdp", "lip_lower", "h2_norm", "lip_T", "bound", "fit_seconds", "lip_seconds",
    "trivial_rmse", "test_mse", "gen_mse", "lip_D", "lip_eps",
]
INT_COLUMNS = ["seed", "n_params", "epochs", "n_z"]
STRING_COLUMNS = [c for c in COLUMNS if c not in FLOAT_COLUMNS + INT_COLUMNS]

TABLE_NAME = "runs.csv"


class ResultsFormatError(ValueError):
    """A table whose columns this suite does not know."""


@contextmanager
def locked(path: Path) -> Iterator[None]:
    """An exclusive lock on ``path`` + ``.lock`` (blocking)."""
    lock_path = path.with_name(path.name + ".lock")
    with open(lock_path, "a") as fh:
        fcntl.flock(fh, fcntl.LOCK_EX)
        try:
            yield
        finally:
            fcntl.flock(fh, fcntl.LOCK_UN)


def _format(value: Any) -> str:
    if value is None:
        return ""
    if isinstance(value, float):
        return repr(value)
    return str(value)


def append_row(table: Path, row: dict[str, Any]) -> None:
    """Append one row (unknown keys are an error; missing ones are left empty). A previous row of
    the same ``run_id`` (a failed attempt, a forced redo, or a twin job that ran at the same
    time) is replaced, so every run stands in the table exactly once."""
    unknown = set(row) - set(COLUMNS)
    if unknown:
        raise ValueError(f"append_row: unknown columns {sorted(unknown)}")
    table.parent.mkdir(parents=True, exist_ok=True)
    with locked(table):
        old = table.read_text() if table.exists() else ""
        if old:
            header = old.splitlines()[0].split(",")
            if header != COLUMNS:
                raise ResultsFormatError(f"{table}: its columns differ from this suite's; "
                                         "write to another results_dir")
        kept = [r for r in csv.reader(io.StringIO(old))][1:] if old else []
        kept = [r for r in kept if r and r[0] != str(row.get("run_id"))]
        buf = io.StringIO()
        writer = csv.writer(buf, lineterminator="\n")
        writer.writerow(COLUMNS)
        writer.writerows(kept)
        writer.writerow([_format(row.get(c)) for c in COLUMNS])
        tmp = table.with_name(f".{table.name}.{os.getpid()}.tmp")
        with open(tmp, "w") as fh:
            fh.write(buf.getvalue())
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, table)


def load(path: str | Path) -> pd.DataFrame:
    """Read a runs table with typed columns; refuse a file whose columns are not this suite's."""
    path = Path(path)
    if path.is_dir():
        path = path / TABLE_NAME
    if not path.is_file():
        raise FileNotFoundError(f"{path}: no results table")
    df = pd.read_csv(path, dtype=str, keep_default_na=False)
    missing = [c for c in CONTRACT_COLUMNS if c not in df.columns]
    unknown = [c for c in df.columns if c not in COLUMNS]
    if missing or unknown:
        raise ResultsFormatError(
            f"{path}: not a kkl-bench table (missing columns {missing}, unknown columns {unknown})"
        )
    for c in FLOAT_COLUMNS:
        if c in df:
            df[c] = pd.to_numeric(df[c].replace("", None), errors="raise").astype("float64")
    for c in INT_COLUMNS:
        if c in df:
            df[c] = pd.to_numeric(df[c].replace("", None), errors="raise").astype("Int64")
    return df


def ok_run_ids(table: Path) -> set[str]:
    """run_ids with an ``ok`` row (for resuming a sweep)."""
    if not table.exists():
        return set()
    with open(table, newline="") as fh:
        return {r["run_id"] for r in csv.DictReader(fh) if r.get("status") == "ok"}
