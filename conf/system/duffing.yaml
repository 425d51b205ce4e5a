# systems/duffing.py
defaults:
  - /schema/system/system@_here_
  - _self_

name: duffing
params: {}
