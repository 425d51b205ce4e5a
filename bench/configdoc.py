"""``python -m bench.configdoc``: write the configuration reference (:mod:`bench.config.reference`)."""

import sys

from bench.commands.configdoc import main

if __name__ == "__main__":
    sys.exit(main())
