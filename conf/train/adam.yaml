# The suite's default: Adam with a cosine schedule from lr to lr * lr_final
defaults:
  - /schema/train/train@_here_
  - _self_

optimizer: adam
lr: 0.01
epochs: 300
batch_size: 64
schedule: cosine
lr_final: 0.01
