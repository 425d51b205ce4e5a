# HyperKKL's FitzHugh-Nagumo neuron, y = v, input a current (systems/fitzhugh_nagumo.py)
_target_: systems.fitzhugh_nagumo.FitzHughNagumo
