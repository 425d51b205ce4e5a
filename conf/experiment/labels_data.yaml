# @package _global_
# The label-budget study's protocol for the simulated systems (python -m bench.labels): the systems'
# own training data (m = 2000 instants), 3 test trajectories of 60 time units, validation on
# held-out time blocks, 100 epochs at batch 128 (the inputs study's training), no exact constant.
data:
  n_test: 3
  t_test: 60.0
  val_split: blocks
train:
  epochs: 100
  batch_size: 128
lipschitz:
  exact: false
experiment: labels
