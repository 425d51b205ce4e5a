# The Qube's identified model as a simulated system driven by the motor voltage V (systems/qube.py)
_target_: systems.qube.QubeModel
