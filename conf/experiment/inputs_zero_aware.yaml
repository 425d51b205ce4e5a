# @package _global_
# The inputs study's zero-input control (see inputs.yaml): the mlp under each input-aware mode at
# the zero input, beside inputs_zero's ignore, so that what a mode gains from its extra capacity
# is told apart from what it gains from the input.
defaults:
  - inputs_data
  - override /method: mlp
experiment: inputs
hydra:
  sweeper:
    params:
      system: vanderpol,duffing,lorenz,rossler,bioreactor
      kkl.input_mode: filter,affine,hyper
      seed: 0,1,2,3,4
