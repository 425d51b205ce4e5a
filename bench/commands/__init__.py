"""The interface layer: the suite's commands (argv in, exit code out), above every stage.

The stages (config, data, training, certificates, store, pipeline, sweep, methods, systems)
never import from here, so that a command's help text or message is no part of any run's
identity (:mod:`bench.store.identity`). ``python -m bench.X`` shims and ``kkl-bench`` call
these ``main()`` functions.
"""
