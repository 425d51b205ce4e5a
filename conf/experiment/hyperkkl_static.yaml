# @package _global_
# HyperKKL's "autonomous" baseline on the suite (see hyperkkl.yaml): the static map (input_mode
# ignore) trained on the zero input, tested on each of their regimes.
defaults:
  - hyperkkl_data
  - override /method: mlp
experiment: hyperkkl
hydra:
  sweeper:
    params:
      system: duffing_hyperkkl,vanderpol_hyperkkl,rossler_hyperkkl,fitzhugh_nagumo
      test_input: zero,constant,sinusoid,square_hyperkkl
      seed: 0,1,2,3,4
