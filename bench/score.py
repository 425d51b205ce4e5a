"""``python -m bench.score method=NAME``: your observer on the leaderboard's tasks (:mod:`bench.commands.score`)."""

import sys

from bench.commands.score import main

if __name__ == "__main__":
    sys.exit(main())
