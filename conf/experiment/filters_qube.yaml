# @package _global_
# The learned-filters study (python -m bench.filters), the Qube recordings (the qube study's protocol): the mlp on the task's fixed filter; 5 seeds.
defaults:
  - qube_data
  - override /method: mlp
experiment: filters
lipschitz:
  exact: false
hydra:
  sweeper:
    params:
      seed: 0,1,2,3,4
