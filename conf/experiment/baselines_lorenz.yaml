# @package _global_
# The baselines study (python -m bench.baselines), the paper's Lorenz system, autonomous: the mlp; 5 seeds.
defaults:
  - baselines_data
  - override /method: mlp
experiment: baselines
hydra:
  sweeper:
    params:
      system: lorenz
      noise: 0,0.1
      seed: 0,1,2,3,4
