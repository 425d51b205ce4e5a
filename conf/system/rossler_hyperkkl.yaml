# HyperKKL's Rossler parameters a = b = 0.1, c = 14, y = x2 (systems/rossler.py)
_target_: systems.rossler.RosslerHyperKKL
