# @package _global_
# The double pendulum study (python -m bench.pendulum): wm over gamma, trained on pieces 1-20 of
# the recording, tested on pieces 21-26, 5 seeds. Its companions: pendulum_nets (the other
# networks), pendulum_model (mlp and wm trained on the identified model), pendulum_kalman (ekf,
# ukf) and pendulum_energy (an interleaved split: one test piece per energy level).
defaults:
  - pendulum_data
  - override /method: wm
experiment: pendulum
hydra:
  sweeper:
    params:
      gamma: 1,10,100,1000
      seed: 0,1,2,3,4
