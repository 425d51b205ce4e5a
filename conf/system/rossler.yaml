# systems/rossler.py
defaults:
  - /schema/system/system@_here_
  - _self_

name: rossler
params:
  a: 0.2
  b: 0.2
  c: 5.7
