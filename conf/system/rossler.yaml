# Rossler system, y = x2 (systems/rossler.py)
_target_: systems.rossler.Rossler
