# The EDMD observer: a lifted linear model, its error bound and a gain from LMIs (methods/edmd.py)
_target_: methods.edmd.EDMDConfig
