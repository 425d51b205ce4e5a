"""``python -m bench.checks``: check systems' Jacobians and batched f (:mod:`bench.commands.checks`)."""

import sys

from bench.commands.checks import main

if __name__ == "__main__":
    sys.exit(main())
