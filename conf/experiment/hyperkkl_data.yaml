# @package _global_
# HyperKKL's protocol (Shaaban, Sayed, Niazi & Johansson 2026; as read from their code,
# yehias21/HyperKKL): t in [0, 50], dt = 0.05, no noise, the observer from z = 0, scored from
# t = 5 (their "steady-state SMAPE", test_smape here) over 100 test trajectories; their systems'
# filter A = -diag(1..5), B = 1 (the systems' defaults; Rossler's A is -diag(1..7) here, a dense
# 7 x 7 A there). Not theirs: the suite's simulation (LSODA, the input in continuous time; theirs
# RK4 with u averaged over each step), 20 training trajectories and 4000 samples per run (their
# training set sizes are not restated), the suite's networks, and the inputs study's shorter
# training (Adam, 100 epochs at batch 128; Psi in 300 steps from 1000 samples of each kind).
data:
  t_end: 50
  dt: 0.05
  burn_in: 5
  t_test: 50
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
