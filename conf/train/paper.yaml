# The paper's training (Sec. IV): SGD, learning rate 1e-3, 300 epochs. The paper does not give
# the batch size; 64 is this suite's choice.
defaults:
  - /schema/train/train@_here_
  - _self_

optimizer: sgd
lr: 0.001
epochs: 300
batch_size: 64
schedule: none
lr_final: 1.0
