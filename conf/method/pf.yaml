# Bootstrap particle filter with the true model (filterpy's resampling; methods/pf.py). Q = q I per
# step, P0 = p0 diag(var x), R = max(sigma^2, r_floor); particles, resampling scheme and threshold.
_target_: methods.pf.PFConfig
