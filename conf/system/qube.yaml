# Quanser QUBE-Servo 2 recordings (systems/qube.py): x = (theta, alpha, theta_dot, alpha_dot),
# alpha from the hanging position; system.output=theta|alpha|both; data.train_on=model trains
# on the identified model.
_target_: systems.qube.Qube
