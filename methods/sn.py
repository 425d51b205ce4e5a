"""``sn``: spectral normalization. Every weight is divided by its spectral norm and scaled by
gamma^(1/L) (L linear layers), so prod_l ||W_l||_2 = gamma exactly (Miyato et al., ICLR 2018).

torch's ``torch.nn.utils.parametrizations.spectral_norm`` estimates sigma_max by power iteration
on one 2-D weight of one module; the suite trains stacks of networks (weights ``(K, out, in)``),
which that parametrization would flatten into one matrix. Here sigma_max is exact in float64
(:func:`bench.training.relu_net.sigma_max`: the same numbers as ``torch.linalg.matrix_norm(ord=2)``,
from an eigendecomposition, with the gradient u v^T), during training and in the exported
weights alike; tests/test_designs.py checks the normalized weight against torch's
parametrization (converged) on the same parameters.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, ClassVar

from methods.normalized import NormalizedConfig, NormalizedObserver

if TYPE_CHECKING:
    import torch


def spectral_normalize(V: torch.Tensor) -> torch.Tensor:
    """V / sigma_max(V), batched: ``(K, out, in)``; a zero matrix stays zero."""
    import torch  # (here: the record below is checked before torch is imported)

    from bench.training.relu_net import sigma_max

    sigma = sigma_max(V)
    return V / torch.where(sigma > 0, sigma, 1.0).view(-1, 1, 1)


class SNObserver(NormalizedObserver):
    name = "sn"
    normalize = staticmethod(spectral_normalize)
    split = "even"


@dataclass(frozen=True, kw_only=True)
class SNConfig(NormalizedConfig):
    """``method=sn``: ``gamma`` is the prior bound, split evenly over the layers."""

    name: ClassVar[str] = "sn"
    # A training step's cost per network relative to wm's, for balancing the batched sweep's
    # stacks over the processes (the designs study measured 0.23 s per network against wm's 0.21 s).
    train_cost: ClassVar[float] = 1.1
    observer: ClassVar[type[NormalizedObserver]] = SNObserver
