"""Hydra plugins of kkl-bench: the sweeper ``hydra/sweeper=kkl`` (every job composed and checked
before the first runs, whatever the launcher) and the launcher ``hydra/launcher=batched`` (a
thin adapter over :func:`bench.sweep.batched.run_batched`: the sweep's networks trained as stacks)."""
