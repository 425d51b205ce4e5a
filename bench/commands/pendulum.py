"""The command of :mod:`bench.studies.pendulum`."""

from __future__ import annotations

import sys

from bench.commands.study import run_study
from bench.studies import pendulum as study
from bench.studies.pendulum import COLLECTED, EXPERIMENTS, draw, write_report


def main(argv: list[str] | None = None) -> int:
    return run_study("pendulum", study.__doc__.splitlines()[0], EXPERIMENTS, COLLECTED,
                     ["experiment", "method", "data.train_on", "gamma", "seed"], draw, write_report, argv,
                     folder="double_pendulum")


if __name__ == "__main__":
    sys.exit(main())
