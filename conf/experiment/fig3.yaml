# @package _global_
# Fig. 3: observers trained without noise, tested in noisy environments: test loss versus
# gamma, one curve per environment sigma, 5 seeds.
defaults:
  - paper_data
  - override /method: wm
experiment: fig3
noise: 0.0
lipschitz:
  exact: false  # lip_exact on the Fig. 2 networks only: bench.studies.paper's time budget
hydra:
  sweeper:
    params:
      gamma: 1,3,10,30,100,300,1000
      test_noise: 0.1,0.3,1,3,10
      seed: 0,1,2,3,4
