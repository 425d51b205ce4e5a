# @package _global_
# Fig. 4: true versus estimated states of the gamma = 10 noiselessly trained observer at
# sigma = 0.1, 0.3, 1, 3 (estimates saved for bench.studies.plot; the training is fig3's, cached).
defaults:
  - paper_data
  - override /method: wm
experiment: fig4
save_estimates: true
gamma: 10.0
noise: 0.0
seed: 0
hydra:
  sweeper:
    params:
      test_noise: 0.1,0.3,1,3
