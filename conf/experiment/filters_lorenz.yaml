# @package _global_
# The learned-filters study (python -m bench.filters), the paper's Lorenz system at four measurement noise levels (sigma = 0, 0.1, 1, 10 in training and test): the mlp on the task's fixed filter; 5 seeds.
defaults:
  - baselines_data
  - override /method: mlp
experiment: filters
hydra:
  sweeper:
    params:
      system: lorenz
      noise: 0,0.1,1,10
      seed: 0,1,2,3,4
