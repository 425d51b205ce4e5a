# @package _global_
# The baselines study (python -m bench.baselines), the paper's Lorenz system, autonomous: the EKF and UKF with the true (recorded systems: published and identified) model and with a wrong one; 5 seeds.
defaults:
  - baselines_data
  - override /method: ekf
experiment: baselines
hydra:
  sweeper:
    params:
      system: lorenz
      noise: 0,0.1
      method: ekf,ukf
      method.noise_from: train
      method.model_error: 0,0.02,0.05,0.1,0.2,0.5
      seed: 0,1,2,3,4
