# @package _global_
# The learned-filters study (python -m bench.filters), the double pendulum recordings (the double pendulum study's protocol): the sequence models gru and ssm (no filter, no model); 5 seeds.
defaults:
  - pendulum_data
  - override /method: gru
experiment: filters
lipschitz:
  exact: false
hydra:
  sweeper:
    params:
      method: gru,ssm
      seed: 0,1,2,3,4
