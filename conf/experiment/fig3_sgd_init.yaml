# @package _global_
# The labelled initialization variant of fig3_sgd at gamma = 1000 (see fig2_sgd_init.yaml).
defaults:
  - fig3_sgd
experiment: fig3_sgd_init
method:
  init: unit_gain
hydra:
  sweeper:
    params:
      gamma: 1000
      test_noise: 0.1,0.3,1,3,10
      seed: 0,1,2,3,4
