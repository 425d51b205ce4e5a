# @package _global_
# The double pendulum study's sim-to-real rows (see pendulum.yaml): the mlp trained on the
# identified model, scored on the recording's test pieces.
defaults:
  - pendulum_data
  - override /method: mlp
experiment: pendulum
data:
  train_on: model
hydra:
  sweeper:
    params:
      seed: 0,1,2,3,4
