"""The stack of plain ReLU MLPs that ``mlp`` and ``pon`` train (torch; apart from their records,
which a run's config is checked with before torch is imported)."""

from __future__ import annotations

import math

import torch
from torch import nn

from bench.training.relu_net import Weights
from bench.training.train import StackModel


class MLPStack(StackModel):
    """K plain ReLU MLPs with weights ``W_l (K, out, in)`` and biases ``b_l (K, out)``."""

    def __init__(self, widths: list[int], K: int) -> None:
        super().__init__()
        self.widths = widths
        f64 = torch.float64
        self.W = nn.ParameterList(
            [nn.Parameter(torch.zeros(K, o, i, dtype=f64)) for i, o in zip(widths[:-1], widths[1:], strict=False)]
        )
        self.b = nn.ParameterList(
            [nn.Parameter(torch.zeros(K, o, dtype=f64)) for o in widths[1:]]
        )

    def init_member(self, k: int, gen: torch.Generator, out_bias: torch.Tensor) -> None:
        """PyTorch's default Linear initialization, U(-1/sqrt(in), 1/sqrt(in)) for weights and
        hidden biases; output bias = ``out_bias`` (the training mean of x)."""
        with torch.no_grad():
            last = len(self.W) - 1
            for i, (W, b) in enumerate(zip(self.W, self.b, strict=False)):
                bound = 1.0 / math.sqrt(W.shape[-1])
                W[k] = (2 * torch.rand(W.shape[1:], generator=gen, dtype=torch.float64) - 1) * bound
                if i < last:
                    b[k] = (2 * torch.rand(b.shape[1:], generator=gen, dtype=torch.float64) - 1) * bound
                else:
                    b[k] = out_bias

    def explicit(self) -> Weights:
        return list(zip(self.W, self.b, strict=False))
