"""``python -m bench.baselines``: learned observers against filters that learn or are given a
wrong model (:mod:`bench.studies.baselines`)."""

import sys

from bench.commands.baselines import main

if __name__ == "__main__":
    sys.exit(main())
