"""The tidy results table: one row per run in ``${results_dir}/runs.csv``.

Columns: the suite's contract (``CONTRACT_COLUMNS``), its extras, and one column per setting named by its
dotted config key (``system.params.rho``, ``method.q``, ``train.lr``, ``data.m``, ``kkl.A``; a
user's system or method brings its own). The header grows when a row brings a setting column the
table lacks.

Appends cost O(1) in the table's size: under an exclusive lock (``filelock``) one line is appended
and synced, so parallel jobs never interleave; an append that fails midway (a full disk) is cut
back, leaving the table as it was. Writes go to a symlinked table's target. A line that does
not parse against the header is never deleted silently: a writer that leaves it out copies it,
with its line number, to ``runs.csv.rejected`` and says so on stderr. A run that is run again (a failed attempt, a
forced redo, a twin job) appends a new row; readers keep the last row of each ``run_id``, so
every run stands in the table once. The file is rewritten (atomically: a temporary file renamed
over it, keeping only each run's last row) only when the header grows, or by :func:`compact`.
"""

from __future__ import annotations

import csv
import io
import os
import sys
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    import pandas as pd

# The contract's columns, in order (never renamed); then the columns this suite adds.
CONTRACT_COLUMNS = [
    "run_id", "status", "system", "method", "gamma", "weight", "noise", "test_noise", "seed",
    "n_params", "train_mse", "val_mse", "test_rmse", "lip_pon", "lip_sdp", "lip_lower",
    "h2_norm", "lip_T", "bound", "fit_seconds", "lip_seconds", "run_dir",
]
EXTRA_COLUMNS = [
    "experiment", "hidden", "optimizer", "epochs", "n_z", "trivial_rmse", "test_mse", "gen_mse",
    "lip_D", "lip_eps", "sdp_method", "lip_exact", "lip_exact_seconds", "alpha", "threads", "cache", "force", "save_estimates",
    "save_sample", "estimate_seconds_per_step", "diverged", "bound_corrected", "code_version", "source_hash", "torch_version", "created",
    "fit_cached", "bound_heldout", "input", "test_input", "test_smape", "test_smape_component", "tag",
    "lip_rkhs",
]
COLUMNS = CONTRACT_COLUMNS + EXTRA_COLUMNS
# Fixed columns added after tables were shipped, in the order they were added: a table written
# before one of them is read as it is and widened when a row brings it.
LATER_COLUMNS = ["lip_rkhs"]
# A scored table's own columns (the leaderboard's runs.csv, bench.studies.leaderboard), after a
# run's: read by load, never written by a run.
SCORE_COLUMNS = ["task", "task_version", "task_digest", "entry", "setting", "score"]
RATIO_PREFIX = "ratio_"  # ratio_NAME: a scored state's test RMSE over the constant predictor's
SETTING_PREFIXES = ("system.", "method.", "train.", "data.", "kkl.", "lipschitz.", "input.", "test_input.")
PER_STATE_PREFIX = "rmse_"  # rmse_NAME: the test RMSE of one state (names from the system)
TRIVIAL_PREFIX = "trivial_rmse_"  # trivial_rmse_NAME: the constant predictor's, for scale

FLOAT_COLUMNS = [
    "gamma", "weight", "noise", "test_noise", "train_mse", "val_mse", "test_rmse", "lip_pon",
    "lip_sdp", "lip_lower", "h2_norm", "lip_T", "bound", "fit_seconds", "lip_seconds",
    "trivial_rmse", "test_mse", "gen_mse", "lip_D", "lip_eps", "alpha", "estimate_seconds_per_step",
    "bound_corrected", "lip_exact", "lip_exact_seconds", "bound_heldout", "test_smape", "test_smape_component",
    "lip_rkhs",
]
INT_COLUMNS = ["seed", "n_params", "epochs", "n_z", "threads"]
BOOL_COLUMNS = ["cache", "force", "save_estimates", "save_sample", "diverged", "fit_cached"]
STRING_COLUMNS = [c for c in COLUMNS if c not in FLOAT_COLUMNS + INT_COLUMNS + BOOL_COLUMNS]

TABLE_NAME = "runs.csv"


class ResultsFormatError(ValueError):
    """A table whose columns or rows this suite does not know."""


class TableNotWritable(ValueError):
    """A results folder, table, lock file or ``by_id`` folder that a run could not write."""


REJECTED_SUFFIX = ".rejected"


def check_writable(results_dir: Path) -> None:
    """At the boundary, before any work: ``results_dir`` is a writable folder, and its table,
    the table's lock file and ``by_id`` (where they exist) are what a run writes to: a writable
    regular file (through a symlink: its target), a regular file, a writable folder. Raises
    :class:`TableNotWritable` with one line."""
    table = (results_dir / TABLE_NAME).resolve()
    lock = table.with_name(table.name + ".lock")
    by_id = results_dir / "by_id"
    for path, kind in ((table, "file"), (lock, "file"), (by_id, "folder")):
        if not (path.exists() or path.is_symlink()):
            continue
        if kind == "file" and not path.is_file():
            raise TableNotWritable(f"{path}: must be a regular file (it is a {_kind(path)})")
        if kind == "folder" and not path.is_dir():
            raise TableNotWritable(f"{path}: must be a folder (it is a {_kind(path)})")
        if kind == "folder" and not os.access(path, os.W_OK | os.X_OK):
            raise TableNotWritable(f"{path}: not writable")
        if kind == "file":
            try:  # what an append does (root passes os.access; an immutable file still refuses)
                open(path, "a").close()
            except OSError as exc:
                raise TableNotWritable(f"{path}: not writable ({exc.strerror})") from None
    if not os.access(table.parent, os.W_OK | os.X_OK):
        raise TableNotWritable(f"{table.parent}: not writable")


def _kind(path: Path) -> str:
    if path.is_symlink() and not path.exists():
        return "broken symlink"
    return "folder" if path.is_dir() else "special file" if path.exists() else "missing path"


def set_aside(table: Path, lines: list[tuple[int, str, str]]) -> None:
    """Copy lines left out of ``table`` (line number, why, raw text) to ``runs.csv.rejected``
    and say so on stderr: never a silent deletion."""
    if not lines:
        return
    side = table.with_name(table.name + REJECTED_SUFFIX)
    with open(side, "a") as fh:
        for n, why, text in lines:
            fh.write(f"# line {n} of {table.name} ({why})\n{text.rstrip(chr(10))}\n")
    print(f"warning: {table}: {len(lines)} line(s) that do not parse set aside in {side} "
          f"(line {', '.join(str(n) for n, _, _ in lines)})", file=sys.stderr)


def is_setting_column(name: str) -> bool:
    """A column whose name the run brings: a setting (``train.lr``) or a per-state RMSE."""
    for prefix in (PER_STATE_PREFIX, TRIVIAL_PREFIX):
        if name.startswith(prefix):
            return len(name) > len(prefix)
    return name.startswith(SETTING_PREFIXES) and len(name.split(".")[-1]) > 0


def header_for(columns: set[str] | list[str]) -> list[str]:
    """The canonical column order: the fixed columns, then the setting columns sorted."""
    return COLUMNS + sorted(c for c in set(columns) if c not in COLUMNS)


@contextmanager
def locked(path: Path) -> Iterator[None]:
    """An exclusive lock on ``path`` + ``.lock`` (blocking; ``filelock``: any platform)."""
    from filelock import FileLock

    with FileLock(str(path.with_name(path.name + ".lock"))):
        yield


def _format(value: Any) -> str:
    if value is None:
        return ""
    if isinstance(value, float):
        return repr(value)
    return str(value)


def _line(header: list[str], row: dict[str, Any]) -> str:
    buf = io.StringIO()
    csv.writer(buf, lineterminator="\n").writerow([_format(row.get(c)) for c in header])
    return buf.getvalue()


def _csv_lines(table: Path, text: str) -> list[list[str]]:
    """The CSV lines of a table's text; a field beyond the csv module's limit (no row of this
    suite's has one) is :class:`ResultsFormatError`."""
    try:
        return list(csv.reader(io.StringIO(text)))
    except csv.Error as exc:
        raise ResultsFormatError(f"{table}: not a kkl-bench table ({exc})") from None


def _first_line(table: Path) -> list[str] | None:
    """A table's header (None for an empty file), read as UTF-8 CSV, or :class:`ResultsFormatError`."""
    try:
        with open(table, newline="", encoding="utf-8") as fh:
            return next(csv.reader(fh), None)
    except UnicodeDecodeError:
        raise ResultsFormatError(f"{table}: not a kkl-bench table (not UTF-8 text)") from None
    except csv.Error as exc:
        raise ResultsFormatError(f"{table}: not a kkl-bench table ({exc})") from None


def _read_header(table: Path) -> list[str] | None:
    if not table.exists() or table.stat().st_size == 0:
        return None
    header = _first_line(table)
    if header is None:
        return None
    fixed = next((f for f in _fixed_forms() if header[:len(f)] == f), None)
    if fixed is None or not all(is_setting_column(c) for c in header[len(fixed):]):
        raise ResultsFormatError(f"{table}: its columns differ from this suite's; write to another results_dir")
    return header


def _fixed_forms() -> list[list[str]]:
    """The fixed columns as this suite writes them, then as earlier versions did (without the
    :data:`LATER_COLUMNS` added since)."""
    return [[c for c in COLUMNS if c not in LATER_COLUMNS[k:]] for k in range(len(LATER_COLUMNS), -1, -1)]


def _write_table(table: Path, header: list[str], rows: list[dict[str, Any]]) -> None:
    table = table.resolve()  # a symlinked table: its target is rewritten, the link stays
    tmp = table.with_name(f".{table.name}.{os.getpid()}.tmp")
    with open(tmp, "w") as fh:
        fh.write(",".join(header) + "\n")
        for row in rows:
            fh.write(_line(header, row))
        fh.flush()
        os.fsync(fh.fileno())
    os.replace(tmp, table)


def _mend_tail(table: Path, header: list[str]) -> None:
    """A last line without its newline: a complete row (it parses against the header) gets its
    newline; anything else (a job killed inside its write) is set aside, then cut."""
    with open(table, "rb+") as fh:
        size = fh.seek(0, os.SEEK_END)
        if size == 0:
            return
        fh.seek(size - 1)
        if fh.read(1) == b"\n":
            return
        fh.seek(0)
        data = fh.read()
        start = data.rfind(b"\n") + 1
        tail = data[start:].decode(errors="replace")
        try:
            fields = next(csv.reader(io.StringIO(tail)), [])
        except csv.Error:  # (a field beyond the csv module's limit: no row of this suite's)
            fields = []
        problem = _row_problem(header, fields)
        if problem is None:
            fh.write(b"\n")
            return
        set_aside(table, [(data.count(b"\n") + 1, f"torn: {problem}", tail)])
        fh.truncate(start)


def _row_problem(header: list[str], fields: list[str]) -> str | None:
    """Why ``fields`` is not a row of a table with ``header`` (None: it is one)."""
    if len(fields) != len(header):
        return f"{len(fields)} fields for {len(header)} columns"
    status = fields[1]
    if status != "ok" and not status.startswith("failed"):
        return f"unknown status {status!r}"
    for name, value in zip(header, fields, strict=True):
        if value and (name in FLOAT_COLUMNS or name in INT_COLUMNS or name in BOOL_COLUMNS) \
                and not _parses(value, name):
            return f"column {name} does not parse ({value!r})"
    return None


def append_row(table: Path, row: dict[str, Any]) -> None:
    """Append one row (unknown keys are an error; missing ones are left empty), O(1) in the
    table's size unless the row brings a new setting column."""
    unknown = [k for k in row if k not in COLUMNS and not is_setting_column(k)]
    if unknown:
        raise ValueError(f"append_row: unknown columns {sorted(unknown)}")
    table.parent.mkdir(parents=True, exist_ok=True)
    table = table.resolve()  # a symlinked table: rows go to its target
    with locked(table):
        header = _read_header(table)
        if header is None:
            _write_table(table, header_for(row), [row])
            return
        if set(row) <= set(header):
            _mend_tail(table, header)
            line = _line(header, row).encode()
            fd = os.open(table, os.O_WRONLY | os.O_APPEND)
            try:
                size = os.fstat(fd).st_size
                try:
                    view = memoryview(line)
                    while view:  # a write may take only part of the line
                        view = view[os.write(fd, view):]
                    os.fsync(fd)
                except OSError:  # a full disk: cut back to the table as it was, then say why
                    os.ftruncate(fd, size)
                    raise
            finally:
                os.close(fd)
            return
        raw, _ = _raw_rows(table, strict=False, set_aside_bad=True)
        _write_table(table, header_for(set(header) | set(row)), [*kept_rows(raw), row])


def _raw_rows(table: Path, strict: bool, set_aside_bad: bool = False) -> tuple[list[dict[str, str]], int]:
    """The table's rows as strings, in file order. A row that does not parse against the header
    (a wrong number of fields, an unknown status, a number that is not one) raises, or with
    ``strict=False`` is left out and counted (and with ``set_aside_bad`` copied to the sidecar
    file: the caller is about to rewrite the table). A last line without its newline that
    parses is a complete row; one that does not is an append being written, left out."""
    text = table.read_text(encoding="utf-8", errors="replace")
    lines = _csv_lines(table, text)
    if not lines:
        return [], 0
    rows, bad = _parse_rows(table, lines[0], lines[1:], not text.endswith("\n"), strict, first=2)
    if set_aside_bad:
        raw = text.split("\n")
        set_aside(table, [(n, why, raw[n - 1] if n - 1 < len(raw) else "") for n, why in bad])
    elif bad:
        print(f"warning: {table}: left out {len(bad)} line(s) that do not parse (line "
              f"{', '.join(str(n) for n, _ in bad)}); the file is unchanged", file=sys.stderr)
    return rows, len(bad)


def _parse_rows(table: Path, header: list[str], lines: list[list[str]], torn_tail: bool, strict: bool,
                first: int) -> tuple[list[dict[str, str]], list[tuple[int, str]]]:
    """:func:`_raw_rows` of the records ``lines`` (the first is line ``first`` of the file):
    the rows, and the line numbers (with why) of those left out."""
    rows, bad = [], []
    last = first + len(lines) - 1
    for n, fields in enumerate(lines, start=first):
        if not fields:
            continue
        problem = _row_problem(header, fields)
        if problem and n == last and torn_tail:
            bad.append((n, f"torn: {problem}"))  # an append still being written (or killed)
            continue
        if problem:
            if strict:
                raise ResultsFormatError(f"{table}: row {n} does not parse ({problem}); "
                                         "load(..., strict=False) leaves such rows out")
            bad.append((n, problem))
            continue
        rows.append(dict(zip(header, fields)))
    return rows, bad


def latest_rows(rows: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """The last row of each run_id, in the order of first appearance."""
    last: dict[str, dict[str, Any]] = {}
    for r in rows:
        last.pop(r["run_id"], None)
        last[r["run_id"]] = r
    return list(last.values())


def kept_rows(rows: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """What a rewrite of the table keeps: the last row of each run_id and, where that row is not
    ok, the run's last ok row just before it (a failed rerun never deletes a complete row;
    :func:`load` still reads the last), in the order of first appearance."""
    last = latest_rows(rows)
    last_ok = {r["run_id"]: r for r in rows if r.get("status") == "ok"}
    out = []
    for r in last:
        ok = last_ok.get(r["run_id"])
        if r.get("status") != "ok" and ok is not None:
            out.append(ok)
        out.append(r)
    return out


def compact(path: str | Path) -> int:
    """Rewrite a table with only the last row of each run (what :func:`load` reads anyway), and
    a run's last ok row where a later row failed (:func:`kept_rows`); returns the number of
    superseded rows removed. Lines that do not parse are set aside in ``runs.csv.rejected``
    (and said on stderr), not deleted."""
    table = _table_path(path).resolve()
    with locked(table):
        header = _read_header(table)
        if header is None:
            return 0
        raw, _ = _raw_rows(table, strict=False, set_aside_bad=True)
        rows = kept_rows(raw)
        _write_table(table, header, rows)
        return len(raw) - len(rows)


def _table_path(path: str | Path) -> Path:
    path = Path(path)
    return path / TABLE_NAME if path.is_dir() else path


def load(path: str | Path, strict: bool = True) -> pd.DataFrame:
    """Read a runs table with typed columns, one row per run (its last). A file whose columns
    are not this suite's is refused; so is one with rows that do not parse, unless
    ``strict=False``, which drops them (their count in ``df.attrs["dropped_rows"]``)."""
    import pandas as pd  # here: a run's process writes tables and never loads one (0.13 s of imports)

    path = _table_path(path)
    if not path.is_file():
        raise FileNotFoundError(f"{path}: no results table")
    header = _first_line(path) or []
    missing = [c for c in CONTRACT_COLUMNS if c not in header]
    unknown = [c for c in header if c not in COLUMNS and c not in SCORE_COLUMNS and not is_setting_column(c)
               and not (c.startswith(RATIO_PREFIX) and len(c) > len(RATIO_PREFIX))]
    if missing or unknown:
        raise ResultsFormatError(
            f"{path}: not a kkl-bench table (missing columns {missing}, unknown columns {unknown})"
        )
    raw, dropped = _raw_rows(path, strict)
    df = pd.DataFrame(latest_rows(raw), columns=header, dtype=str)
    for c in df.columns:
        values = df[c].replace("", None)
        try:
            if c in FLOAT_COLUMNS or c == "score":
                df[c] = pd.to_numeric(values, errors="raise").astype("float64")
            elif c in INT_COLUMNS or c == "task_version":
                df[c] = pd.to_numeric(values, errors="raise").astype("Int64")
            elif c in BOOL_COLUMNS:
                df[c] = values.map({"True": True, "False": False, None: None}).astype("boolean")
            elif c not in STRING_COLUMNS:  # a setting: numeric if every value is
                numeric = pd.to_numeric(values, errors="coerce")
                if numeric.notna().sum() == values.notna().sum():
                    df[c] = numeric
        except (ValueError, TypeError) as exc:
            bad = next((i for i, v in enumerate(values) if v is not None and not _parses(v, c)), 0)
            raise ResultsFormatError(f"{path}: column {c} of run {df.run_id.iloc[bad]} does not parse "
                                     f"({exc})") from None
    df.attrs["dropped_rows"] = dropped
    return df


def _parses(value: str, column: str) -> bool:
    try:
        float(value)
        return True
    except ValueError:
        return column in BOOL_COLUMNS and value in ("True", "False")


# ok_run_ids' reading of each table so far: (file identity, bytes read, the next line's number,
# header, result).
_OK_SEEN: dict[Path, tuple[tuple[int, int], int, int, list[str], dict[str, float]]] = {}


def ok_run_ids(table: Path) -> dict[str, float]:
    """The run_ids whose last row is ``ok``, with their validation loss (NaN where empty), for
    resuming a sweep. A table that does not parse raises :class:`ResultsFormatError` (a run
    must not append to it).

    Every job of a sweep asks before it runs, so the answer is kept per table and brought up to
    date from the rows appended since (appends only add whole lines at the end): the cost is the
    new rows', not the table's. A table rewritten meanwhile (a new column, a compaction: another
    file, or a shorter one) is read from its first row again, and a tail not yet complete is read
    again next time."""
    header = _read_header(table) if table.exists() else None
    if header is None:
        _OK_SEEN.pop(table, None)
        return {}
    st = table.stat()
    ident = (st.st_dev, st.st_ino)
    seen = _OK_SEEN.get(table)
    if seen is None or seen[0] != ident or seen[1] > st.st_size or seen[3] != header:
        with open(table, "rb") as fh:  # from the first row on (line 2, after the header)
            seen = (ident, len(fh.readline()), 2, header, {})
    _, offset, line, _, done = seen
    with open(table, "rb") as fh:
        fh.seek(offset)
        raw = fh.read()
    try:
        text = raw.decode()
    except UnicodeDecodeError:
        raise ResultsFormatError(f"{table}: not a kkl-bench table (not UTF-8 text); "
                                 "write to another results_dir") from None
    lines = _csv_lines(table, text)
    complete = not text or text.endswith("\n")
    rows, _ = _parse_rows(table, header, lines, not complete, True, first=line)
    done = dict(done)
    _apply_ok(done, rows)
    if complete:
        _OK_SEEN[table] = (ident, offset + len(raw), line + len(lines), header, done)
    else:  # an append being written: the rows are read again next time
        _OK_SEEN.pop(table, None)
    return dict(done)


def _apply_ok(done: dict[str, float], rows: list[dict[str, str]]) -> None:
    """Bring ``done`` up to date with rows in file order: a run's last row decides."""
    for r in rows:
        if r.get("status") == "ok":
            done[r["run_id"]] = float(r.get("val_mse") or "nan")
        else:
            done.pop(r["run_id"], None)


def best_per_method(df: pd.DataFrame, by: tuple[str, ...] = ("system", "method", "noise", "test_noise"),
                    on: str = "val_mse") -> pd.DataFrame:
    """Per group of ``by`` (by default: each method on each system and noise), the ok row of
    least ``on``. Validation losses are compared only within a method: a model-based filter's
    validation loss (on its own validation trajectory, with the model it was given) is not on
    the learned observers' scale, so the best of a mixed table is a per-method choice, then a
    comparison of the chosen rows' test metrics."""
    ok = df[(df.status == "ok") & df[on].notna()]
    keys = [k for k in by if k in ok.columns]
    idx = ok.groupby(keys, dropna=False)[on].idxmin()
    return ok.loc[idx.values].sort_values(keys, kind="stable").reset_index(drop=True)
