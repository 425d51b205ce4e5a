# @package _global_
# Reference lines of Fig. 3: MLP, pon (trained noiselessly), the EKF and the UKF (q tuned per test
# sigma: conf/tuning/kalman.yaml), in the same environments.
defaults:
  - paper_data
experiment: fig3_ref
noise: 0.0
lipschitz:
  exact: false  # lip_exact on the Fig. 2 networks only: bench.studies.paper's time budget
hydra:
  sweeper:
    params:
      method: mlp,pon,ekf,ukf
      test_noise: 0.1,0.3,1,3,10
      seed: 0,1,2,3,4
