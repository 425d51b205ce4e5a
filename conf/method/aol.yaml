# Almost-orthogonal-layer ReLU network (methods/aol.py); its bound is the top-level gamma.
_target_: methods.aol.AOLConfig
gamma: ${gamma}
