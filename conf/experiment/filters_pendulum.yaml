# @package _global_
# The learned-filters study (python -m bench.filters), the double pendulum recordings (the double pendulum study's protocol): the mlp on the task's fixed filter; 5 seeds.
defaults:
  - pendulum_data
  - override /method: mlp
experiment: filters
lipschitz:
  exact: false
hydra:
  sweeper:
    params:
      seed: 0,1,2,3,4
