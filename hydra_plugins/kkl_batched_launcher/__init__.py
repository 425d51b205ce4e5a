"""Hydra launcher ``hydra/launcher=batched``: trains a sweep's networks as stacks first, then
runs the jobs in parallel through joblib (each job finds its trained network in the cache)."""
