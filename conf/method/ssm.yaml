# A stack of diagonal linear recurrences (LRU/S4D-style, stable by construction) over the measured
# outputs and inputs, (y, u) -> x_hat, trained on windows of the training trajectories (methods/ssm.py).
_target_: methods.ssm.SSMConfig
