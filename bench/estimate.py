"""``python -m bench.estimate``: apply a trained observer to a recording (:mod:`bench.pipeline.estimate`)."""

import sys

from bench.commands.estimate import main

if __name__ == "__main__":
    sys.exit(main())
