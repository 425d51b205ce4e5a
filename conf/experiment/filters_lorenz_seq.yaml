# @package _global_
# The learned-filters study (python -m bench.filters), the paper's Lorenz system at four measurement noise levels (sigma = 0, 0.1, 1, 10 in training and test): the sequence models gru and ssm (no filter, no model); 5 seeds.
defaults:
  - baselines_data
  - override /method: gru
experiment: filters
hydra:
  sweeper:
    params:
      system: lorenz
      noise: 0,0.1,1,10
      method: gru,ssm
      seed: 0,1,2,3,4
