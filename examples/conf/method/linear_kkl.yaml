# A user's own observer (examples/linear_kkl.py)
_target_: linear_kkl.LinearKKLConfig
