# The UKF on a model identified from the training data by SINDy (methods/sindy_kalman.py)
_target_: methods.sindy_kalman.SindyUKFConfig
