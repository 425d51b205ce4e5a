# @package _global_
# The QUBE protocol of the learn_observe_KKL repository (Buisson-Fenet et al., "Towards gain
# tuning for numerical KKL observers"), the recordings' source: trained on the identified model
# only; n_z = 5 with the poles of a 5th-order analog Bessel filter at cut-off 2 pi omega_c,
# omega_c = 1, ..., 5; a 5 x 50 ReLU network; scored on recording 4 from t = 0 over 8 s (no
# scoring burn-in), per-state RMSE. Recording 4 is a test recording here; the others except 8-10
# give the model's initial states and the constant predictor. Scored on every recorded sample of
# the window (about 4 ms apart) rather than on their 0.04 s grid. Run apart:
#   python -m bench.run -m hydra/launcher=batched +experiment=qube_peer
defaults:
  - override /system: qube
  - override /method: mlp
experiment: qube_peer
data:
  train_on: model
  train_files: [1, 2, 3, 5, 6, 7]
  test_files: [4]
  score_from: 0.0
  score_for: 8.0
kkl:
  bessel_order: 5
method:
  hidden: [50, 50, 50, 50, 50]
hydra:
  sweeper:
    params:
      kkl.bessel_cutoff: 6.283185307179586,12.566370614359172,18.84955592153876,25.132741228718345,31.41592653589793
      seed: 0,1,2,3,4
