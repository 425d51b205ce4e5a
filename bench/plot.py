"""``python -m bench.plot``: figures from a results folder (:mod:`bench.studies.plot`)."""

import sys

from bench.studies.plot import main

if __name__ == "__main__":
    sys.exit(main())
