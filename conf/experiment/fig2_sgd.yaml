# @package _global_
# Fig. 2 under the paper's own training protocol (train=paper: SGD at lr 1e-3, no schedule,
# 300 epochs) at batch 64 (the paper gives no batch size). bench.studies.paper runs it beside fig2 (Adam).
defaults:
  - paper_data
  - override /method: wm
  - override /train: paper
experiment: fig2_sgd
hydra:
  sweeper:
    params:
      gamma: 1,3,10,30,100,300,1000
      noise: 1,5,10
      seed: 0,1,2,3,4
