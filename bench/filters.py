"""``python -m bench.filters``: the learned-filters study (:mod:`bench.studies.filters`)."""

import sys

from bench.commands.filters import main

if __name__ == "__main__":
    sys.exit(main())
