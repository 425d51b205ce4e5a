# @package _global_
# Fig. 2 under the paper's protocol with plain SGD, one sample per step (batch 1: 1600 x 300 =
# 480 000 steps per network). Not in bench.studies.paper's default run (about a quarter of an hour on
# two cores): python -m bench.paper --only fig2_sgd1 runs it once; its rows are shipped.
defaults:
  - paper_data
  - override /method: wm
  - override /train: paper
experiment: fig2_sgd1
train:
  batch_size: 1
  compile: "on"  # 480 000 steps a network: the compiled step pays for its compilation many times over
hydra:
  sweeper:
    params:
      gamma: 1,3,10,30,100,300,1000
      noise: 1,5,10
      seed: 0,1,2,3,4
