"""``python -m bench.run system=lorenz method=wm gamma=10``: one run, or a sweep with ``-m``
(the Hydra entry point, :mod:`bench.commands.run`)."""

import sys

if __name__ == "__main__":
    # A batched sweep's workers' server starts importing now, beside this process's imports.
    from bench.sweep.pool import die_with_study, start_early

    die_with_study()  # started by a study: end with it
    start_early(sys.argv[1:])

    from bench.commands.run import cli

    cli()
