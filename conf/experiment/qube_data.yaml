# @package _global_
# The qube study's shared settings (not the paper's: a recorded pendulum, 32-32 networks,
# m = 6000 samples of recordings 1-7): minibatches of 256 at lr 3e-3 for 150 epochs, which
# reached the test accuracy of batch 64 at lr 1e-3 and 300 epochs in a tenth of the steps.
defaults:
  - override /system: qube
train:
  batch_size: 256
  lr: 0.003
  epochs: 150
