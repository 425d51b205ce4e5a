# Unscented Kalman filter (filterpy, Merwe scaled sigma points), same model and noise settings.
defaults:
  - /schema/method/ukf@_here_
  - _self_

name: ukf
q: 1.0e-4
p0: 1.0
r_floor: 1.0e-6
n_sub: 1
alpha: 0.5
model: {}
