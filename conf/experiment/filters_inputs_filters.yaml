# @package _global_
# The learned-filters study (python -m bench.filters), Van der Pol and the reversed Duffing oscillator driven by multisines: the EKF and the UKF with the true model (on the recordings: parameters identified on the training recordings), told the training noise; 5 seeds.
defaults:
  - baselines_data
  - override /method: ekf
experiment: filters
hydra:
  sweeper:
    params:
      system: vanderpol,duffing
      input: multisine
      method: ekf,ukf
      method.noise_from: train
      seed: 0,1,2,3,4
