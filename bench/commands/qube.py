"""The command of :mod:`bench.studies.qube`."""

from __future__ import annotations

import sys

from bench.commands.study import run_study
from bench.studies import qube as study
from bench.studies.qube import EXPERIMENTS, draw, write_report


def main(argv: list[str] | None = None) -> int:
    return run_study("qube", study.__doc__.splitlines()[0], EXPERIMENTS, ["qube"],
                     ["method", "data.train_on", "gamma", "seed"], draw, write_report, argv)


if __name__ == "__main__":
    sys.exit(main())
