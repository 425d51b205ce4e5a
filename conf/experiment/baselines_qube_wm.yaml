# @package _global_
# The baselines study (python -m bench.baselines), the Qube recordings (the qube study's protocol): wm over three prior bounds (chosen by validation); 5 seeds.
defaults:
  - qube_data
  - override /method: wm
experiment: baselines
hydra:
  sweeper:
    params:
      gamma: 3,30,300
      seed: 0,1,2,3,4
