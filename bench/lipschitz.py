"""``python -m bench.lipschitz``: certify a saved network (weights.npz) (:mod:`bench.certificates.lipsdp`)."""

import sys

from bench.commands.lipschitz import main

if __name__ == "__main__":
    sys.exit(main())
