# @package _global_
# The Fig. 3 reference filters told no more than the learned observers: R and the tuned q for the
# training noise (sigma = 0 here: R is the floor, q the table's smallest sigma's), not the test
# environment's (method.noise_from=train). Beside fig3_ref, which tells them the test sigma.
defaults:
  - paper_data
  - override /method: ekf
experiment: fig3_ref_honest
noise: 0.0
method:
  noise_from: train
hydra:
  sweeper:
    params:
      method: ekf,ukf
      test_noise: 0.1,0.3,1,3,10
      seed: 0,1,2,3,4
