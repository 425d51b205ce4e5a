# systems/vanderpol.py
name: vanderpol
params: {}
