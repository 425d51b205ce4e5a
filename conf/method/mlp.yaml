# Unconstrained ReLU MLP
defaults:
  - /schema/method/mlp@_here_
  - _self_

name: mlp
hidden: [8, 8]
