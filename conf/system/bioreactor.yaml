# A chemostat with Monod kinetics, y = X, input the dilution rate (systems/bioreactor.py)
_target_: systems.bioreactor.Bioreactor
