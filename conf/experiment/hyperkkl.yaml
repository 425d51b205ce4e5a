# @package _global_
# HyperKKL's benchmark on the suite (run apart: python -m bench.inputs --only hyperkkl): their four
# systems and input regimes (zero; constant c ~ U(-1, 1); sinusoid A ~ U(0.1, 1), w ~ U(0.5, 3);
# square A ~ U(0.1, 1), w ~ U(0.5, 2) without a phase: the families' defaults), each input-aware mode trained and
# tested on the regime, 5 seeds. Its companion hyperkkl_static is their "autonomous" static map:
# trained on the zero input, tested on every regime.
defaults:
  - hyperkkl_data
  - override /method: mlp
experiment: hyperkkl
hydra:
  sweeper:
    params:
      system: duffing_hyperkkl,vanderpol_hyperkkl,rossler_hyperkkl,fitzhugh_nagumo
      input: zero,constant,sinusoid,square_hyperkkl
      kkl.input_mode: filter,affine,hyper
      seed: 0,1,2,3,4
