"""``sn``: spectral normalization. Every weight is divided by its spectral norm and scaled by
gamma^(1/L) (L linear layers), so prod_l ||W_l||_2 = gamma exactly (Miyato et al., ICLR 2018).

torch's ``torch.nn.utils.parametrizations.spectral_norm`` estimates sigma_max by power iteration
on one 2-D weight of one module; the suite trains stacks of networks (weights ``(K, out, in)``),
which that parametrization would flatten into one matrix. Here sigma_max is exact in float64
(``torch.linalg.matrix_norm(ord=2)``, differentiated through the SVD), during training and in the
exported weights alike; tests/test_designs.py checks the normalized weight against torch's
parametrization (converged) on the same parameters.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import torch

from methods.normalized import NormalizedConfig, NormalizedObserver


def spectral_normalize(V: torch.Tensor) -> torch.Tensor:
    """V / sigma_max(V), batched: ``(K, out, in)``; a zero matrix stays zero."""
    sigma = sigma_max(V)
    return V / torch.where(sigma > 0, sigma, 1.0).view(-1, 1, 1)


def sigma_max(V: torch.Tensor) -> torch.Tensor:
    """The largest singular value of each ``V[k]``, ``(K,)``, with its gradient u v^T (u, v the
    top singular vectors). The same numbers as ``torch.linalg.matrix_norm(V, ord=2)`` (tested),
    from one symmetric eigendecomposition of the smaller Gram matrix instead of an SVD and its
    backward pass: a third of the cost on a stack of 8 x 8 weights."""
    return _SigmaMax.apply(V)


class _SigmaMax(torch.autograd.Function):
    @staticmethod
    def forward(ctx, V: torch.Tensor) -> torch.Tensor:  # noqa: ANN001
        wide = V.shape[-2] < V.shape[-1]
        Vt = V.transpose(-1, -2)
        evals, evecs = torch.linalg.eigh(torch.bmm(V, Vt) if wide else torch.bmm(Vt, V))
        sigma = evals[:, -1].clamp_min(0.0).sqrt()
        top = evecs[:, :, -1]  # u (left) for a wide V, v (right) otherwise
        other = torch.bmm(Vt if wide else V, top.unsqueeze(-1)).squeeze(-1)
        other = other / torch.where(sigma > 0, sigma, 1.0).unsqueeze(-1)
        u, v = (top, other) if wide else (other, top)
        ctx.save_for_backward(u, v)
        return sigma

    @staticmethod
    @torch.autograd.function.once_differentiable
    def backward(ctx, g: torch.Tensor) -> torch.Tensor:  # noqa: ANN001
        u, v = ctx.saved_tensors
        return g.view(-1, 1, 1) * u.unsqueeze(-1) * v.unsqueeze(-2)


class SNObserver(NormalizedObserver):
    name = "sn"
    normalize = staticmethod(spectral_normalize)
    split = "even"


@dataclass(frozen=True, kw_only=True)
class SNConfig(NormalizedConfig):
    """``method=sn``: ``gamma`` is the prior bound, split evenly over the layers."""

    name: ClassVar[str] = "sn"
    observer: ClassVar[type[NormalizedObserver]] = SNObserver
