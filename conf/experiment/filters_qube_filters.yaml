# @package _global_
# The learned-filters study (python -m bench.filters), the Qube recordings (the qube study's protocol): the EKF and the UKF with the true model (on the recordings: parameters identified on the training recordings), told the training noise; 5 seeds.
defaults:
  - qube_data
  - override /method: ekf
experiment: filters
lipschitz:
  exact: false
hydra:
  sweeper:
    params:
      method: ekf,ukf
      method.noise_from: train
      method.params: identified
      seed: 0,1,2,3,4
