# @package _global_
# The baselines study (python -m bench.baselines), Van der Pol and the reversed Duffing oscillator driven by multisines: the EKF and UKF on a SINDy model, q chosen by validation; 5 seeds.
defaults:
  - baselines_data
  - override /method: sindy_ekf
experiment: baselines
hydra:
  sweeper:
    params:
      system: vanderpol,duffing
      input: multisine
      noise: 0,0.1
      method: sindy_ekf,sindy_ukf
      method.q: 1e-8,1e-5,1e-2
      seed: 0,1,2,3,4
