"""``python -m bench.labels``: the label-budget study (:mod:`bench.studies.labels`)."""

import sys

from bench.commands.labels import main

if __name__ == "__main__":
    sys.exit(main())
