# Unscented Kalman filter (filterpy, Merwe scaled sigma points; methods/ukf.py), same settings.
_target_: methods.ukf.UKFConfig
