# Extended Kalman filter with the true model (filterpy; methods/ekf.py). Q = q I, P0 = p0 diag(var x),
# R = max(test_noise^2, r_floor); model: parameters the filter uses instead of the true ones.
_target_: methods.ekf.EKFConfig
