# Unconstrained ReLU MLP (methods/mlp.py)
_target_: methods.mlp.MLPConfig
