# @package _global_
# The qube study's model-based filters (see qube.yaml): the identified model, the recorded
# output. Without added noise a filter's estimate does not depend on the seed: one seed.
defaults:
  - qube_data
  - override /method: ekf
experiment: qube
hydra:
  sweeper:
    params:
      method: ekf,ukf
      method.params: published,identified
      seed: 0
