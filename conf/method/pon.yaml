# ReLU MLP trained with loss + weight * prod_l ||W_l||_2
defaults:
  - /schema/method/pon@_here_
  - _self_

name: pon
hidden: [8, 8]
weight: 0.001
