# @package _global_
# The learned-filters study (python -m bench.filters), the paper's Lorenz system at four measurement noise levels (sigma = 0, 0.1, 1, 10 in training and test): kkl_learned with the Wang-Manchester map at gamma = 30 (the middle of wm's grid), the filter learned at 1e-2; 5 seeds.
defaults:
  - baselines_data
  - override /method: kkl_learned
experiment: filters
hydra:
  sweeper:
    params:
      system: lorenz
      noise: 0,0.1,1,10
      method.map: wm
      gamma: 30
      method.lr_filter: 0.01
      seed: 0,1,2,3,4
