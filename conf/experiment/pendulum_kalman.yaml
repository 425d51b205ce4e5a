# @package _global_
# The double pendulum study's model-based filters (see pendulum.yaml): the model with its published
# parameters and with parameters identified on the training pieces (method.params), the
# recorded output phi1, q and r_floor the system's (chosen on the training pieces). Without added
# noise a filter's estimate does not depend on the seed: one seed.
defaults:
  - pendulum_data
  - override /method: ekf
experiment: pendulum
hydra:
  sweeper:
    params:
      method: ekf,ukf
      method.params: published,identified
      seed: 0
