"""``python -m bench.pendulum``: the double pendulum study (:mod:`bench.studies.pendulum`)."""

import sys

from bench.commands.pendulum import main

if __name__ == "__main__":
    sys.exit(main())
