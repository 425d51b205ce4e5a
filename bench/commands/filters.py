"""The command of :mod:`bench.studies.filters`."""

from __future__ import annotations

import sys

from bench.commands.study import run_study
from bench.studies import filters as study
from bench.studies.filters import EXPERIMENTS, draw, write_report


def main(argv: list[str] | None = None) -> int:
    return run_study("filters", study.__doc__.splitlines()[0], EXPERIMENTS, ["filters"],
                     ["system", "noise", "method", "method.map", "method.lr_filter", "gamma", "seed"],
                     draw, write_report, argv)


if __name__ == "__main__":
    sys.exit(main())
