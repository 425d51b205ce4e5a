# Wang-Manchester Lipschitz-bounded network (methods/wm.py); its bound is the top-level gamma.
_target_: methods.wm.WMConfig
gamma: ${gamma}
