# @package _global_
# The double pendulum study's sim-to-real rows (see pendulum.yaml): mlp and wm at gamma 10
# trained on the identified model, scored on the recording's test pieces.
defaults:
  - pendulum_data
  - override /method: mlp
experiment: pendulum
gamma: 10
data:
  train_on: model
hydra:
  sweeper:
    params:
      method: mlp,wm
      seed: 0,1,2,3,4
