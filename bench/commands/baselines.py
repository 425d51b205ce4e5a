"""The command of :mod:`bench.studies.baselines`."""

from __future__ import annotations

import sys

from bench.commands.study import run_study
from bench.studies import baselines as study
from bench.studies.baselines import EXPERIMENTS, draw, write_report


def main(argv: list[str] | None = None) -> int:
    return run_study("baselines", study.__doc__.splitlines()[0], EXPERIMENTS, ["baselines"],
                     ["system", "noise", "method", "method.params", "method.model_error", "gamma", "seed"],
                     draw, write_report, argv)


if __name__ == "__main__":
    sys.exit(main())
