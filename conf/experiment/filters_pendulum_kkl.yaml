# @package _global_
# The learned-filters study (python -m bench.filters), the double pendulum recordings (the double pendulum study's protocol): kkl_learned (map mlp) with the filter's learning rate 0 (the task's filter, kept) and 1e-2; 5 seeds.
defaults:
  - pendulum_data
  - override /method: kkl_learned
experiment: filters
lipschitz:
  exact: false
hydra:
  sweeper:
    params:
      method.lr_filter: 0,0.01
      seed: 0,1,2,3,4
