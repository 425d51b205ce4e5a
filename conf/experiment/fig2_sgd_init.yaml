# @package _global_
# A labelled variant of fig2_sgd at gamma = 1000, where the paper's SGD diverges on some seeds:
# the same draw of wm's initial parameters with the output layer's Y divided by gamma
# (method.init=unit_gain), so that the initial map's gain does not grow with gamma. The paper
# does not describe its initialization.
defaults:
  - fig2_sgd
experiment: fig2_sgd_init
method:
  init: unit_gain
hydra:
  sweeper:
    params:
      gamma: 1000
      noise: 1,5,10
      seed: 0,1,2,3,4
