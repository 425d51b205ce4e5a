# Van der Pol with HyperKKL's benchmark's horizon, y = x1 (systems/vanderpol.py)
_target_: systems.vanderpol.VanDerPolHyperKKL
