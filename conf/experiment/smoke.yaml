# @package _global_
# A tiny sweep for CI and for trying a launcher: 2 gammas x 2 seeds on short data.
defaults:
  - override /method: wm
experiment: smoke
data:
  t_end: 60
  m: 400
  n_test: 1
  t_test: 40
train:
  epochs: 4
hydra:
  sweeper:
    params:
      gamma: 1,10
      seed: 0,1
