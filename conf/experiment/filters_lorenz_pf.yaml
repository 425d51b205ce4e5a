# @package _global_
# The learned-filters study (python -m bench.filters), the paper's Lorenz system at four measurement noise levels (sigma = 0, 0.1, 1, 10 in training and test): the particle filter with the true model (on the recordings: parameters identified on the training recordings), told the training noise, over its validation grid (q, and the floor of R; 1000 particles); 5 seeds.
defaults:
  - baselines_data
  - override /method: pf
experiment: filters
hydra:
  sweeper:
    params:
      system: lorenz
      noise: 0,0.1,1,10
      method.q: 1e-5,1e-3,1e-2
      method.r_floor: 1e-6,0.01
      method.noise_from: train
      seed: 0,1,2,3,4
