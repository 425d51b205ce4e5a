"""``python -m bench.plot``: figures from any results folder (:mod:`bench.commands.plot`;
``--paper``: the paper's figures, :mod:`bench.studies.plot`)."""

import sys

from bench.commands.plot import main

if __name__ == "__main__":
    sys.exit(main())
