"""The command of :mod:`bench.studies.table_plot` (``--paper``: :mod:`bench.studies.plot`'s figures)."""

from __future__ import annotations

import sys
from pathlib import Path

from bench.help import command_parser
from bench.store.results import load
from bench.studies.table_plot import EPILOG, METRICS, PlotError, plot_table, select


def main(argv: list[str] | None = None) -> int:
    parser = command_parser("python -m bench.plot", "Draw a figure (PNG and PDF) from any results folder: a metric against a swept key, "
                    "one line per method and per other varying setting, the mean over seeds with a band.", EPILOG)
    parser.add_argument("dir", help="a results folder (its runs.csv) or a runs.csv")
    parser.add_argument("--metric", default="test_rmse", help=f"the y axis (default test_rmse; one of {', '.join(METRICS)})")
    parser.add_argument("--x", help="the x axis: a numeric setting column (default: the one that takes most values)")
    parser.add_argument("--where", action="append", default=[], metavar="KEY=VALUE",
                        help="only the rows with this value (repeatable), e.g. --where noise=1")
    parser.add_argument("--out", help="where the figures go (default: the results folder)")
    parser.add_argument("--paper", action="store_true",
                        help="draw the paper's figures from a study folder (runs.csv, sample.csv, trajectories.csv)")
    args = parser.parse_args(sys.argv[1:] if argv is None else argv)
    source = Path(args.dir)
    out = Path(args.out) if args.out else (source if source.is_dir() else source.parent)
    try:
        if args.paper:  # the paper's figures, into the study folder
            from bench.studies.plot import plot_all

            paths = plot_all(source)
        else:
            paths = plot_table(select(load(source), args.where), out, args.metric, args.x)
    except (FileNotFoundError, PlotError, ValueError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    for p in paths:
        print(p)
    return 0


if __name__ == "__main__":
    sys.exit(main())
