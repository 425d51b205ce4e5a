# @package _global_
# Fig. 2: training / validation loss, prior bound and posterior LipSDP constant versus gamma,
# one panel per training noise sigma (test environment = training noise), 5 seeds.
defaults:
  - paper_data
  - override /method: wm
experiment: fig2
lipschitz:
  exact: false  # lip_exact on the paper protocol's Fig. 2 networks (fig2_sgd, fig2_sgd1): the time budget
hydra:
  sweeper:
    params:
      gamma: 1,3,10,30,100,300,1000
      noise: 1,5,10
      seed: 0,1,2,3,4
