"""``python -m bench.qube``: the Qube hardware study (:mod:`bench.studies.qube`)."""

import sys

from bench.commands.qube import main

if __name__ == "__main__":
    sys.exit(main())
