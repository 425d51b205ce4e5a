# @package _global_
# The qube study's shared settings (not the paper's: a recorded pendulum, 32-32 networks,
# m = 6000 samples of recordings 1-7): minibatches of 256 at lr 3e-3 for 150 epochs, a fifth of
# the default training's cost per network and a little less accurate (mlp alpha at 0.45 of the
# constant predictor against 0.44: the README's check).
defaults:
  - override /system: qube
data:
  val_split: blocks  # held-out time blocks of the training recordings
train:
  batch_size: 256
  lr: 0.003
  epochs: 150
