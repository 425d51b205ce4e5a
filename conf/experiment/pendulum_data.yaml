# @package _global_
# The double pendulum study's shared settings (python -m bench.pendulum): the recorded double
# pendulum, output phi1, training pieces 1-20, test pieces 21-26, validation on held-out time
# blocks of the training pieces; minibatches of 256 at lr 2e-2 for 150 epochs, an eighth of the
# default training's steps. Measured with
#   python -m bench.run -m hydra/launcher=batched +experiment=pendulum_data method=mlp,pon seed=0,1,2 \
#       train.batch_size=128,256 train.lr=0.01,0.02
# the mlp's ratios on phi2, dphi1, dphi2 (mean of 3 seeds) are 0.46, 0.19, 0.36 here against
# 0.49, 0.18, 0.36 at batch 128, lr 1e-2, and pon's 0.57, 0.18, 0.43 against 0.53, 0.17, 0.38.
defaults:
  - override /system: double_pendulum
data:
  val_split: blocks
train:
  batch_size: 256
  lr: 0.02
  epochs: 150
