# @package _global_
# The recorded QUBE-Servo 2 study (python -m bench.qube): wm over gamma, trained on the
# recordings 1-7 and on the identified model (sim-to-real), tested on recordings 8-10, 5 seeds.
# Its companions: qube_nets (mlp, pon) and qube_kalman (ekf, ukf).
defaults:
  - qube_data
  - override /method: wm
experiment: qube
hydra:
  sweeper:
    params:
      gamma: 1,3,10,30,100,300,1000
      data.train_on: recordings,model
      seed: 0,1,2,3,4
