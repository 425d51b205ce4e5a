"""``python -m bench.designs``: the Lipschitz designs study (:mod:`bench.studies.designs`)."""

import sys

from bench.commands.designs import main

if __name__ == "__main__":
    sys.exit(main())
