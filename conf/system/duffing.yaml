# systems/duffing.py
name: duffing
params: {}
