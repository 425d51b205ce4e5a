# @package _global_
# The double pendulum study's shared settings (python -m bench.pendulum): the recorded double
# pendulum, output phi1, training pieces 1-20, test pieces 21-26, validation on held-out time
# blocks of the training pieces; minibatches of 128 at lr 1e-2 for 150 epochs (half the default
# training's steps: mlp's ratios 0.51, 0.16, 0.32 on phi2, dphi1, dphi2 against 0.49, 0.12,
# 0.40 at the default, seed 0).
defaults:
  - override /system: double_pendulum
data:
  val_split: blocks
train:
  batch_size: 128
  lr: 0.01
  epochs: 150
