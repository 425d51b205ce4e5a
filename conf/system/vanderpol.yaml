# systems/vanderpol.py
defaults:
  - /schema/system/system@_here_
  - _self_

name: vanderpol
params:
  mu: 1.0
