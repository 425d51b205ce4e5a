# @package _global_
# (Not in the paper) the filter-dimension question: the Fig. 2 protocol with n_z = 7 = 2n + 1,
# the KKL existence condition, beside the paper's n_z = 4. The rates span the paper's range
# geometrically, A = -diag(1, 2^0.5, 2, 2^1.5, 4, 2^2.5, 8), B = 1.
defaults:
  - paper_data
  - override /method: wm
experiment: fig2_nz7
kkl:
  A: [[-1.0, 0, 0, 0, 0, 0, 0], [0, -1.4142135623730951, 0, 0, 0, 0, 0], [0, 0, -2.0, 0, 0, 0, 0],
      [0, 0, 0, -2.8284271247461903, 0, 0, 0], [0, 0, 0, 0, -4.0, 0, 0], [0, 0, 0, 0, 0, -5.656854249492381, 0],
      [0, 0, 0, 0, 0, 0, -8.0]]
  B: [1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0]
lipschitz:
  exact: false  # lip_exact off here: it would not fit bench.studies.paper's time budget
hydra:
  sweeper:
    params:
      gamma: 1,3,10,30,100,300,1000
      noise: 1,5,10
      seed: 0,1,2,3,4
