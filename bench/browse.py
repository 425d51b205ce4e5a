"""``python -m bench.browse``: a static results browser (:mod:`bench.studies.browse`)."""

import sys

from bench.commands.browse import main

if __name__ == "__main__":
    sys.exit(main())
