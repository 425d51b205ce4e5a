# Kernel ridge regression for T_dagger, with its certified Lipschitz constant (methods/kernel.py)
_target_: methods.kernel.KernelConfig
