# @package _global_
# The baselines study's shared protocol for the simulated systems (python -m bench.baselines): the
# inputs study's (inputs_data: 100 time units of training trajectories, 1000 samples, 3 test
# trajectories of 60, 100 epochs at batch 128, held-out time blocks).
defaults:
  - inputs_data
experiment: baselines
