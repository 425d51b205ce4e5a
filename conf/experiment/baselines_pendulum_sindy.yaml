# @package _global_
# The baselines study (python -m bench.baselines), the double pendulum recordings (the double pendulum study's protocol): the EKF and UKF on a SINDy model, q chosen by validation; 5 seeds.
defaults:
  - pendulum_data
  - override /method: sindy_ekf
experiment: baselines
hydra:
  sweeper:
    params:
      method: sindy_ekf,sindy_ukf
      method.q: 1e-8,1e-5,1e-2
      seed: 0,1,2,3,4
