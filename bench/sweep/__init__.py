"""Batched sweeps: compose and check every job with Hydra, train the sweep's networks in
stacks, certify them, run the jobs (:mod:`bench.sweep.batched`), in worker processes that are
forked safely and die with their launcher (:mod:`bench.sweep.pool`)."""
