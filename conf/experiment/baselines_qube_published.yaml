# @package _global_
# The baselines study (python -m bench.baselines), the Qube recordings (the qube study's protocol): the EKF and UKF with
# the published parameters (method.params=published); 5 seeds.
defaults:
  - qube_data
  - override /method: ekf
experiment: baselines
hydra:
  sweeper:
    params:
      method: ekf,ukf
      method.noise_from: train
      method.params: published
      seed: 0,1,2,3,4
