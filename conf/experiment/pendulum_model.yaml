# @package _global_
# The double pendulum study's mlp trained on the identified model (see pendulum.yaml).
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
