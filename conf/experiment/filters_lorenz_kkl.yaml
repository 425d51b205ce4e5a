# @package _global_
# The learned-filters study (python -m bench.filters), the paper's Lorenz system at four measurement noise levels (sigma = 0, 0.1, 1, 10 in training and test): kkl_learned (map mlp) with the filter's learning rate 0 (the task's filter, kept) and 1e-2; 5 seeds.
defaults:
  - baselines_data
  - override /method: kkl_learned
experiment: filters
hydra:
  sweeper:
    params:
      system: lorenz
      noise: 0,0.1,1,10
      method.lr_filter: 0,0.01
      seed: 0,1,2,3,4
