# @package _global_
# The learned-filters study (python -m bench.filters), the Qube recordings (the qube study's protocol): the sequence models gru and ssm (no filter, no model); 5 seeds.
defaults:
  - qube_data
  - override /method: gru
experiment: filters
lipschitz:
  exact: false
hydra:
  sweeper:
    params:
      method: gru,ssm
      seed: 0,1,2,3,4
