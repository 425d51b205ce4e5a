# The paper's scaled Lorenz system, y = x2 (systems/lorenz.py)
name: lorenz
params: {}   # e.g. {rho: 28.0}; model parameters to change
