"""The stack the norm-bounded designs (``sn``, ``orth``, ``aol``) share, :mod:`methods.normalized`
says how: W_l = c_l N(V_l), ||N(V_l)||_2 <= 1, prod_l c_l = gamma (torch; apart from the designs'
records, which a run's config is checked with before torch is imported)."""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Literal

import torch
from torch import nn

from bench.training.relu_net import Weights
from bench.training.train import StackModel

Normalizer = Callable[[torch.Tensor], torch.Tensor]  # (K, out, in) -> (K, out, in), ||.||_2 <= 1


class NormalizedStack(StackModel):
    """K networks of widths ``widths`` with free weights ``V_l (K, out, in)``, biases
    ``b_l (K, out)`` and prior bounds ``gamma (K,)``; ``normalize`` maps each V_l to a matrix of
    spectral norm at most 1, batched over K."""

    def __init__(self, widths: list[int], gamma: torch.Tensor, normalize: Normalizer,
                 split: Literal["even", "input"]) -> None:
        super().__init__()
        K = gamma.shape[0]
        f64 = torch.float64
        self.widths, self.normalize, self.split = widths, normalize, split
        self.register_buffer("gamma", gamma.to(f64))
        self.V = nn.ParameterList(
            [nn.Parameter(torch.zeros(K, o, i, dtype=f64)) for i, o in zip(widths[:-1], widths[1:], strict=True)])
        self.b = nn.ParameterList([nn.Parameter(torch.zeros(K, o, dtype=f64)) for o in widths[1:]])

    def scales(self) -> list[torch.Tensor]:
        """c_l per layer, ``(K, 1, 1)`` each; their product is gamma."""
        L = len(self.V)
        g = self.gamma.view(-1, 1, 1)
        if self.split == "even":
            return [g ** (1.0 / L)] * L
        return [g] + [torch.ones_like(g)] * (L - 1)

    def init_member(self, k: int, gen: torch.Generator, out_bias: torch.Tensor,
                    weights: Literal["linear", "orthogonal"] = "linear",
                    biases: Literal["linear", "zero"] = "linear") -> None:
        """Network k's free parameters: ``weights`` as torch's Linear (U(-1/sqrt(in), 1/sqrt(in)))
        or orthogonal (torch.nn.init.orthogonal_), hidden ``biases`` as torch's Linear or zero,
        the output bias = ``out_bias`` (the training mean of x)."""
        with torch.no_grad():
            last = len(self.V) - 1
            for i, (V, b) in enumerate(zip(self.V, self.b, strict=True)):
                bound = 1.0 / math.sqrt(V.shape[-1])
                if weights == "orthogonal":
                    V[k] = torch.nn.init.orthogonal_(torch.empty(V.shape[1:], dtype=V.dtype), generator=gen)
                else:
                    V[k] = (2 * torch.rand(V.shape[1:], generator=gen, dtype=V.dtype) - 1) * bound
                if i == last:
                    b[k] = out_bias
                elif biases == "zero":
                    b[k] = 0.0
                else:
                    b[k] = (2 * torch.rand(b.shape[1:], generator=gen, dtype=b.dtype) - 1) * bound

    def explicit_weights(self) -> list[torch.Tensor]:
        return [c * self.normalize(V) for c, V in zip(self.scales(), self.V, strict=True)]

    def explicit(self) -> Weights:
        return list(zip(self.explicit_weights(), self.b, strict=True))
