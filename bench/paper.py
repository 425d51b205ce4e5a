"""``python -m bench.paper``: reproduce the paper's case study (:mod:`bench.studies.paper`)."""

import sys

from bench.commands.paper import main

if __name__ == "__main__":
    sys.exit(main())
