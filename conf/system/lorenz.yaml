# The paper's scaled Lorenz system, y = x2 (systems/lorenz.py); system.params.rho=20 etc.
_target_: systems.lorenz.Lorenz
