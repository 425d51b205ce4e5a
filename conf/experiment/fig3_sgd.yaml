# @package _global_
# Fig. 3 under the paper's own training protocol (train=paper: SGD at lr 1e-3, 300 epochs) at
# batch 64: trained without noise, tested in noisy environments. bench.studies.paper runs it beside fig3.
defaults:
  - paper_data
  - override /method: wm
  - override /train: paper
experiment: fig3_sgd
noise: 0.0
lipschitz:
  exact: false  # lip_exact on the Fig. 2 networks only: bench.studies.paper's time budget
hydra:
  sweeper:
    params:
      gamma: 1,3,10,30,100,300,1000
      test_noise: 0.1,0.3,1,3,10
      seed: 0,1,2,3,4
