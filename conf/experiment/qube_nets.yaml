# @package _global_
# The qube study's unconstrained and product-of-norms networks (see qube.yaml).
defaults:
  - qube_data
  - override /method: mlp
experiment: qube
hydra:
  sweeper:
    params:
      method: mlp,pon
      data.train_on: recordings,model
      seed: 0,1,2,3,4
