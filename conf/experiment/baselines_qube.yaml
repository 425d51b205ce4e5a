# @package _global_
# The baselines study (python -m bench.baselines), the Qube recordings (the qube study's protocol): the mlp; 5 seeds.
defaults:
  - qube_data
  - override /method: mlp
experiment: baselines
hydra:
  sweeper:
    params:
      seed: 0,1,2,3,4
