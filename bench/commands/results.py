"""``python -m bench.results``: read, summarize or compact a results table (:mod:`bench.store.results`)."""

from __future__ import annotations

import sys

from bench.help import command_parser
from bench.store.results import ResultsFormatError, _table_path, best_per_method, compact, load


def main(argv: list[str] | None = None) -> int:
    """``python -m bench.results DIR``: a table's summary; ``--best``, ``--compact``."""
    parser = command_parser(
        "python -m bench.results",
        "Read a results table: how many runs, by status and method; the best row per method "
        "on validation (--best); or rewrite it with each run's last row only (--compact).",
        """examples:
  python -m bench.results outputs                 # runs per method and status
  python -m bench.results outputs --best          # per method, system and noise: the row of least val_mse
  python -m bench.results outputs --compact       # drop superseded rows (lines that do not parse are set aside)

docs: docs/results-table.md""")
    parser.add_argument("dir", help="a results folder (its runs.csv) or a runs.csv")
    parser.add_argument("--best", action="store_true", help="the best row per method on validation loss")
    parser.add_argument("--compact", action="store_true", help="rewrite the table with each run's last row (and its last ok row where a later one failed)")
    args = parser.parse_args(argv)
    try:
        if args.compact:
            print(f"compacted {_table_path(args.dir)}: {compact(args.dir)} superseded rows removed")
            return 0
        df = load(args.dir)
    except (FileNotFoundError, ResultsFormatError, OSError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    if args.best:
        cols = [c for c in ("system", "method", "noise", "test_noise", "gamma", "seed", "val_mse", "test_rmse",
                            "lip_sdp", "run_id") if c in df.columns]
        print(best_per_method(df)[cols].to_string(index=False))
        return 0
    print(f"{_table_path(args.dir)}: {len(df)} runs")
    print(df.groupby(["method", "status"], dropna=False).size().rename("runs").to_string())
    return 0


if __name__ == "__main__":
    sys.exit(main())
