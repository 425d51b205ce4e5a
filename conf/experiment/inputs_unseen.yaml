# @package _global_
# The inputs study's generalization (see inputs.yaml): trained on multisine at amplitude 1 (the
# networks of inputs.yaml, read back from the fit cache), tested on chirp and steps, families never
# seen in training; each run keeps its first test trajectory and estimate (save_estimates).
defaults:
  - inputs_data
  - override /method: mlp
  - override /input: multisine
experiment: inputs_unseen
save_estimates: true
input:
  amplitude: 1
hydra:
  sweeper:
    params:
      system: vanderpol,duffing,lorenz,rossler,bioreactor
      test_input: chirp,steps
      test_input.amplitude: 1
      kkl.input_mode: ignore,filter,affine,hyper
      seed: 0,1,2,3,4
