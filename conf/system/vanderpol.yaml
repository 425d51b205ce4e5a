# Van der Pol oscillator, y = x1 (systems/vanderpol.py)
_target_: systems.vanderpol.VanDerPol
