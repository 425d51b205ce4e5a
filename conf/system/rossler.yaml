# systems/rossler.py
name: rossler
params: {}
