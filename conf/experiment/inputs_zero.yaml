# @package _global_
# The inputs study at the zero input (see inputs.yaml): the mlp and wm of the static map.
defaults:
  - inputs_data
  - override /method: mlp
experiment: inputs
hydra:
  sweeper:
    params:
      system: vanderpol,duffing,lorenz,rossler,bioreactor
      method: mlp,wm
      seed: 0,1,2,3,4
