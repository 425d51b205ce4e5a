"""``aol``: almost-orthogonal layers (Prach & Lampert, ECCV 2022, Theorem 1): W = V D with
D = diag(sum_j |V^T V|_ij)^(-1/2), which has ||W||_2 <= 1 for every V, with no iteration;
gamma is applied at the input, x = f(gamma z).

orthogonium (the library of the AOL authors' group) has AOL for convolutions only
(``AOLConv2D``), no dense layer; these are the few lines of the paper's formula, batched over a
stack. tests/test_designs.py checks them against orthogonium's reparametrizer on 1 x 1
convolution kernels, which are dense layers.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, ClassVar

from methods.normalized import NormalizedConfig, NormalizedObserver

if TYPE_CHECKING:
    import torch


def aol_normalize(V: torch.Tensor) -> torch.Tensor:
    """V diag(sum_j |V^T V|_ij)^(-1/2), batched ``(K, out, in)``; a zero column stays zero."""
    import torch  # (here: the record below is checked before torch is imported)

    t = torch.bmm(V.transpose(-1, -2), V).abs().sum(-1)  # (K, in)
    scale = torch.where(t > 0, t.clamp_min(torch.finfo(V.dtype).tiny).rsqrt(), 0.0)
    return V * scale.unsqueeze(-2)


class AOLObserver(NormalizedObserver):
    name = "aol"
    normalize = staticmethod(aol_normalize)
    split = "input"
    init_weights = "orthogonal"  # V^T V = I there, so D = I: the layer starts orthogonal


@dataclass(frozen=True, kw_only=True)
class AOLConfig(NormalizedConfig):
    """``method=aol``: ``gamma`` is the prior bound, applied at the input."""

    name: ClassVar[str] = "aol"
    # A training step's cost per network relative to wm's, for balancing the batched sweep's
    # stacks over the processes (the designs study measured 0.19 s per network against wm's 0.21 s).
    train_cost: ClassVar[float] = 0.9
    observer: ClassVar[type[NormalizedObserver]] = AOLObserver
