# @package _global_
# The inputs study's model-based filters (see inputs.yaml): the EKF and the UKF, their model driven
# by the input, told the training noise (zero here).
defaults:
  - inputs_data
  - override /method: ekf
experiment: inputs
hydra:
  sweeper:
    params:
      system: vanderpol,duffing,lorenz,rossler,bioreactor
      input: constant,sinusoid,square,multisine,steps
      input.amplitude: 0.5,1
      method: ekf,ukf
      seed: 0,1,2,3,4
