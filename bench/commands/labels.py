"""The command of :mod:`bench.studies.labels`."""

from __future__ import annotations

import sys

from bench.commands.study import run_study
from bench.studies import labels as study
from bench.studies.labels import EXPERIMENTS, draw, write_report


def main(argv: list[str] | None = None) -> int:
    return run_study("labels", study.__doc__.splitlines()[0], EXPERIMENTS, ["labels"],
                     ["system", "method", "data.labels", "gamma", "seed"], draw, write_report, argv)


if __name__ == "__main__":
    sys.exit(main())
