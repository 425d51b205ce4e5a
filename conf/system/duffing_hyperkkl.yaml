# HyperKKL's Duffing oscillator x'' + x + x^3 = u, y = x1 (systems/duffing.py)
_target_: systems.duffing.ForcedDuffing
