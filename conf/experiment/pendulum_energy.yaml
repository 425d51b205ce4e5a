# @package _global_
# The double pendulum study's energy split (see pendulum.yaml): test pieces 5, 10, 15, 20, 25
# (one per energy level, from the chaotic start to the slow end), training on the other 21
# pieces; the mlp, 5 seeds. The study scores each test piece apart (and the EKF of
# pendulum_kalman, which learns nothing from the pieces, on the same pieces).
defaults:
  - pendulum_data
  - override /method: mlp
experiment: pendulum_energy
data:
  train_files: [1, 2, 3, 4, 6, 7, 8, 9, 11, 12, 13, 14, 16, 17, 18, 19, 21, 22, 23, 24, 26]
  test_files: [5, 10, 15, 20, 25]
hydra:
  sweeper:
    params:
      seed: 0,1,2,3,4
