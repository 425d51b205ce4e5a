"""The command of :mod:`bench.studies.plot`."""

from __future__ import annotations

import sys
from pathlib import Path

from bench.studies.plot import plot_all


def main(argv: list[str] | None = None) -> int:
    import argparse

    parser = argparse.ArgumentParser(prog="python -m bench.plot --paper", description=(
        "Draw the paper's figures (PNG and PDF) from the CSVs of a results folder: runs.csv, "
        "sample.csv, trajectories.csv."))
    parser.add_argument("dir", nargs="?", default=str(Path("results") / "paper"),
                        help="the folder with the CSVs, where the figures are written (default: results/paper)")
    out_dir = Path(parser.parse_args(sys.argv[1:] if argv is None else argv).dir)
    try:
        paths = plot_all(out_dir)
    except (FileNotFoundError, ValueError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    for p in paths:
        print(p)
    return 0


if __name__ == "__main__":
    sys.exit(main())
