"""``python -m bench.leaderboard``: every shipped design on every task (:mod:`bench.studies.leaderboard`)."""

import sys

from bench.commands.leaderboard import main

if __name__ == "__main__":
    sys.exit(main())
