# @package _global_
# The learned-filters study (python -m bench.filters), the paper's Lorenz system at four measurement noise levels (sigma = 0, 0.1, 1, 10 in training and test): the EKF and the UKF with the true model (on the recordings: parameters identified on the training recordings), told the training noise; 5 seeds.
defaults:
  - baselines_data
  - override /method: ekf
experiment: filters
hydra:
  sweeper:
    params:
      system: lorenz
      noise: 0,0.1,1,10
      method: ekf,ukf
      method.noise_from: train
      seed: 0,1,2,3,4
