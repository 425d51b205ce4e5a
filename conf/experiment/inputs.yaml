# @package _global_
# The inputs study (python -m bench.inputs): the mlp under every input mode, the four simulated
# systems and the bioreactor, five input families at two amplitudes, 5 seeds, tested on the
# training's family. Its companions: inputs_zero (the zero input), inputs_zero_aware (each input-aware
# mode at the zero input), inputs_wm (wm over gamma),
# inputs_kalman (ekf, ukf) and inputs_unseen (trained on multisine, tested on chirp and steps).
defaults:
  - inputs_data
  - override /method: mlp
experiment: inputs
hydra:
  sweeper:
    params:
      system: vanderpol,duffing,lorenz,rossler,bioreactor
      input: constant,sinusoid,square,multisine,steps
      input.amplitude: 0.5,1
      kkl.input_mode: ignore,filter,affine,hyper
      seed: 0,1,2,3,4
