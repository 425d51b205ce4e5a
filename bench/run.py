"""``python -m bench.run system=lorenz method=wm gamma=10``: one run, or a sweep with ``-m``
(the Hydra entry point, :mod:`bench.commands.run`)."""

import sys

if __name__ == "__main__":
    # A batched sweep's workers' server starts importing now, beside this process's imports.
    from bench.sweep.pool import start_early

    start_early(sys.argv[1:])

    from bench.commands.run import cli

    cli()
