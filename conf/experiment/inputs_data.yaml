# @package _global_
# The inputs study's shared protocol (python -m bench.inputs), shorter than the systems' defaults so
# that its grid of systems x input families x amplitudes x modes x seeds fits a study: 100 time
# units of training trajectories, 1000 samples, 3 test trajectories of 60, 100 epochs at batch 128,
# the input gain of input_mode=affine from 1000 samples of each kind in 300 steps, validation on
# held-out time blocks. No exact Lipschitz constant (LipSDP still certifies every network).
data:
  t_end: 100
  m: 1000
  n_test: 3
  t_test: 60
  val_split: blocks
train:
  epochs: 100
  batch_size: 128
kkl:
  affine_steps: 300
  affine_samples: 1000
lipschitz:
  exact: false
