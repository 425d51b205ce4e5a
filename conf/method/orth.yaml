# Bjorck-orthonormal ReLU network (methods/orth.py); its bound is the top-level gamma.
_target_: methods.orth.OrthConfig
gamma: ${gamma}
