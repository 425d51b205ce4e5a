# @package _global_
# Fig. 1: the noiseless sample (x on the attractor, z coloured by z1); one run whose data set
# bench.studies.paper exports as sample.csv.
defaults:
  - paper_data
  - override /method: wm
experiment: fig1
save_sample: true
gamma: 10.0
noise: 0.0
seed: 0
