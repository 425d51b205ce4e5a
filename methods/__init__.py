"""Observer designs by their CLI name (``method=NAME``); one file per method.

Imports are lazy so that ``methods.relu_net`` can be used by ``bench.train`` without a cycle.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from bench.config import RunSpec
    from methods.base import Observer


def build_observer(spec: RunSpec) -> Observer:
    """The (unfitted) observer a run asks for."""
    common = dict(system=spec.system, kkl=spec.kkl, seed=spec.seed)
    if spec.method == "mlp":
        from methods.mlp import MLPObserver

        return MLPObserver(hidden=spec.hidden, train=spec.train, **common)
    if spec.method == "wm":
        from methods.wm import WMObserver

        return WMObserver(hidden=spec.hidden, train=spec.train, gamma=spec.gamma, **common)
    if spec.method == "pon":
        from methods.pon import PONObserver

        return PONObserver(hidden=spec.hidden, train=spec.train, weight=spec.weight, **common)
    if spec.method in ("ekf", "ukf"):
        kw = {k: spec.method_cfg[k] for k in ("q", "p0", "r_floor", "n_sub", "model", "alpha")
              if k in spec.method_cfg}
        if spec.method == "ekf":
            from methods.ekf import EKFObserver

            return EKFObserver(test_noise=spec.test_noise, **kw, **common)
        from methods.ukf import UKFObserver

        return UKFObserver(test_noise=spec.test_noise, **kw, **common)
    raise ValueError(f"method: {spec.method!r} is not implemented")
