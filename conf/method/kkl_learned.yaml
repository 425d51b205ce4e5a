# The KKL observer with its filter (A, B) learned jointly with the map T_dagger, by backpropagation
# through the exact ZOH recursion over windows of the training trajectories (methods/kkl_learned.py).
# method.map=wm: the Wang-Manchester map of prior bound gamma (the top-level gamma).
_target_: methods.kkl_learned.KKLLearnedConfig
gamma: ${gamma}
