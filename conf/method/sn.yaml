# Spectrally normalized ReLU network (methods/sn.py); its bound is the top-level gamma.
_target_: methods.sn.SNConfig
gamma: ${gamma}
