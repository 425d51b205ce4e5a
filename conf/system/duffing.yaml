# Reversed Duffing oscillator, y = x1 (systems/duffing.py)
_target_: systems.duffing.Duffing
