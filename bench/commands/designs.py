"""The command of :mod:`bench.studies.designs`."""

from __future__ import annotations

import sys

from bench.commands.study import run_study
from bench.studies import designs as study
from bench.studies.designs import EXPERIMENTS, draw, write_report


def main(argv: list[str] | None = None) -> int:
    return run_study("designs", study.__doc__.splitlines()[0], EXPERIMENTS, EXPERIMENTS,
                     ["experiment", "method", "noise", "test_noise", "gamma", "seed"], draw, write_report, argv)


if __name__ == "__main__":
    sys.exit(main())
