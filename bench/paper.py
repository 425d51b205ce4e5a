"""``python -m bench.paper``: reproduce the paper's case study (:mod:`bench.studies.paper`)."""

import sys

from bench.studies.paper import main

if __name__ == "__main__":
    sys.exit(main())
