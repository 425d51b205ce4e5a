# The paper's scaled Lorenz system, y = x2 (systems/lorenz.py)
defaults:
  - /schema/system/system@_here_
  - _self_

name: lorenz
params:      # model parameters (override e.g. system.params.rho=20)
  sigma: 10.0
  rho: 28.0
  beta: 2.6666666666666665
