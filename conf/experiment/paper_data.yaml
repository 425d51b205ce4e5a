# @package _global_
# Shared by the paper's experiments: the paper's training protocol (defaults), and a test set of
# 3 fresh trajectories of 60 time units (40 scored after the burn-in), smaller than a single
# run's default (5 x 120) so that the whole reproduction fits in about two minutes.
data:
  n_test: 3
  t_test: 60.0
