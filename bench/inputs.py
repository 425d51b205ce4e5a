"""``python -m bench.inputs``: the study of observers of systems with inputs (:mod:`bench.studies.inputs`)."""

import sys

from bench.commands.inputs import main

if __name__ == "__main__":
    sys.exit(main())
