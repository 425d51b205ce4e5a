# Lorenz trained and tested at measurement noise 1, the designs study's protocol.
version: 1
doc: >-
  The paper's Lorenz data with Gaussian measurement noise of standard deviation 1 in training and in
  test, validated on held-out time blocks of the training trajectory: the protocol of the designs
  study (conf/experiment/designs.yaml), whose wm, sn, orth and aol runs are reused.
protocol: [+experiment=designs, noise=1]
seeds: [0, 1, 2, 3, 4]
score_states: [x1, x3]
