# @package _global_
# The learned-filters study (python -m bench.filters), the Qube recordings (the qube study's protocol): wm on the task's fixed filter over three prior bounds (chosen by validation); 5 seeds.
defaults:
  - qube_data
  - override /method: wm
experiment: filters
lipschitz:
  exact: false
hydra:
  sweeper:
    params:
      gamma: 3,30,300
      seed: 0,1,2,3,4
