"""``python -m bench.tune_kalman``: tune the Kalman filters' process noise (:mod:`bench.studies.tune_kalman`)."""

import sys

from bench.commands.tune_kalman import main

if __name__ == "__main__":
    sys.exit(main())
