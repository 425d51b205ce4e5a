# @package _global_
# The learned-filters study (python -m bench.filters), the double pendulum recordings (the double pendulum study's protocol): the particle filter with the true model (on the recordings: parameters identified on the training recordings), told the training noise, over its validation grid (q, and the floor of R; 1000 particles); 5 seeds.
defaults:
  - pendulum_data
  - override /method: pf
experiment: filters
lipschitz:
  exact: false
hydra:
  sweeper:
    params:
      method.q: 1e-5,1e-3,1e-2
      method.r_floor: 1e-6,0.01
      method.noise_from: train
      method.params: identified
      seed: 0,1,2,3,4
