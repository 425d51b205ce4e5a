# @package _global_
# The baselines study (python -m bench.baselines), the double pendulum recordings (the double pendulum study's protocol): the EKF and UKF with
# parameters identified on the training recordings (method.params=identified), exact and wrong
# (method.model_error); 5 seeds. With the published parameters: baselines_pendulum_published.
defaults:
  - pendulum_data
  - override /method: ekf
experiment: baselines
hydra:
  sweeper:
    params:
      method: ekf,ukf
      method.noise_from: train
      method.params: identified
      method.model_error: 0,0.02,0.05,0.1,0.2,0.5
      seed: 0,1,2,3,4
