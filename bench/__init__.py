"""kkl-bench: a reproducible benchmark for data-driven nonlinear (KKL) state observers."""

__version__ = "0.1.0"
