# @package _global_
# HyperKKL's protocol (Shaaban, Sayed, Niazi & Johansson 2026; as read from their code,
# yehias21/HyperKKL at commit c947972): their systems (the *_hyperkkl systems and
# fitzhugh_nagumo: their parameters, initial boxes, horizons of 50 time units, FitzHugh-Nagumo's
# 100, and filters: A = -diag(1..5), B = 1, Rossler's dense 7 x 7 M), dt = 0.05, the measured
# output with noise of std 0.01 in training (their add_noise) and none in test, the observer from
# z = 0, scored from t = 5 (their "steady-state SMAPE", test_smape here) over 100 test
# trajectories. Not theirs: the suite's simulation (LSODA, the input in continuous time; theirs
# RK4 with u averaged over each step, and process noise in training), 20 training trajectories and
# 4000 samples per run (their training set sizes are not restated), the suite's networks, and
# the inputs study's shorter training (Adam, 100 epochs at batch 128; Psi in 300 steps from 1000
# samples of each kind).
noise: 0.01
test_noise: 0
data:
  dt: 0.05
  burn_in: 5
  n_test: 100
  n_train: 20
  m: 4000
  val_split: trajectories
train:
  epochs: 100
  batch_size: 128
kkl:
  affine_steps: 300
  affine_samples: 1000
lipschitz:
  exact: false
