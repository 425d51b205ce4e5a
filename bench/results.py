"""``python -m bench.results``: read, summarize or compact a results table (:mod:`bench.store.results`)."""

import sys

from bench.commands.results import main

if __name__ == "__main__":
    sys.exit(main())
