# @package _global_
# The inputs study's Lipschitz-bounded observer (see inputs.yaml): wm at two prior bounds under the
# modes it takes (hyper is HyperKKL's mlp decoder); the study keeps each cell's gamma of least
# validation loss.
defaults:
  - inputs_data
  - override /method: wm
experiment: inputs
hydra:
  sweeper:
    params:
      system: vanderpol,duffing,lorenz,rossler,bioreactor
      input: constant,sinusoid,square,multisine,steps
      input.amplitude: 0.5,1
      kkl.input_mode: ignore,filter,affine
      gamma: 10,100
      seed: 0,1,2,3,4
