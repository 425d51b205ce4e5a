# @package _global_
# The double pendulum study's other networks (see pendulum.yaml): every Lipschitz design at its
# defaults and the plain mlp, trained on the recording; the mlp also on the identified model.
defaults:
  - pendulum_data
  - override /method: mlp
experiment: pendulum
hydra:
  sweeper:
    params:
      method: mlp,pon,sn,orth,aol
      seed: 0,1,2,3,4
