# @package _global_
# The learned-filters study (python -m bench.filters), the Qube recordings (the qube study's protocol): kkl_learned with the Wang-Manchester map at gamma = 30 (the middle of wm's grid), the filter learned at 1e-2; 5 seeds.
defaults:
  - qube_data
  - override /method: kkl_learned
experiment: filters
lipschitz:
  exact: false
hydra:
  sweeper:
    params:
      method.map: wm
      gamma: 30
      method.lr_filter: 0.01
      seed: 0,1,2,3,4
