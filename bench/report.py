"""``python -m bench.report``: a reproduction's REPORT.md from its tables (:mod:`bench.studies.report`)."""

import sys

from bench.commands.report import main

if __name__ == "__main__":
    sys.exit(main())
