# A GRU over the measured outputs and inputs, (y, u) -> x_hat, trained on windows of the training
# trajectories (methods/gru.py, methods/sequence.py): no KKL filter, no model.
_target_: methods.gru.GRUConfig
