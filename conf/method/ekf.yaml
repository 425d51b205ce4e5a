# Extended Kalman filter with the true model (filterpy). Q = q I (q tuned on seed 100, README), P0 = p0 diag(var x),
# R = max(test_noise^2, r_floor); model: parameters the filter uses instead of the true ones.
defaults:
  - /schema/method/ekf@_here_
  - _self_

name: ekf
q: 1.0e-3
p0: 1.0
r_floor: 1.0e-6
n_sub: 1
model: {}
