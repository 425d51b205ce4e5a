"""The command of :mod:`bench.studies.inputs`."""

from __future__ import annotations

import sys

from bench.commands.study import run_study
from bench.studies.inputs import APART, EXPERIMENTS, TAGS, draw, report


def main(argv: list[str] | None = None) -> int:
    return run_study(
        "inputs",
        "Observers of systems with inputs: the mlp under every input mode (ignore, filter, affine, hyper), wm at "
        "its best prior bound, the EKF and UKF, on four simulated systems and the bioreactor, five input "
        "families at two amplitudes, and generalization to input families never seen in training.",
        EXPERIMENTS, TAGS, ["experiment", "system", "input", "input.amplitude", "method", "kkl.input_mode",
                            "gamma", "test_input", "seed"],
        draw, report, argv, apart=APART)


if __name__ == "__main__":
    sys.exit(main())
