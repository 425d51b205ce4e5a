# @package _global_
# The label-budget study (python -m bench.labels), the double pendulum recordings (the double pendulum study's protocol): the mlp, the states of only K training
# samples kept (data.labels; null: every one); 5 seeds.
defaults:
  - pendulum_data
  - override /method: mlp
experiment: labels
lipschitz:
  exact: false
hydra:
  sweeper:
    params:
      data.labels: 10,30,100,300,1000,null
      seed: 0,1,2,3,4
