# @package _global_
# The baselines study (python -m bench.baselines), the double pendulum recordings (the double pendulum study's protocol): the mlp; 5 seeds.
defaults:
  - pendulum_data
  - override /method: mlp
experiment: baselines
hydra:
  sweeper:
    params:
      seed: 0,1,2,3,4
