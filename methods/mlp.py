"""``mlp``: the KKL observer with an unconstrained ReLU MLP (the same widths as wm)."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import ClassVar

import torch
from torch import nn

from bench.train import StackModel
from methods.base import BuildContext, NeuralKKLObserver, NeuralMethodConfig
from methods.relu_net import Weights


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


@dataclass(frozen=True, kw_only=True)
class MLPConfig(NeuralMethodConfig):
    """``method=mlp``: only the widths."""

    name: ClassVar[str] = "mlp"
    # A training step's cost per network relative to wm's, for balancing the batched sweep's
    # stacks over the processes: set when a stack of 70 stepped in 0.82 ms against wm's 1.63 ms
    # (by autograd); with the backward pass written out, 0.61 ms against 1.73 ms
    # (``python -m bench.perf --only steps``).
    train_cost: ClassVar[float] = 0.5

    def build(self, ctx: BuildContext) -> MLPObserver:
        return MLPObserver(ctx.system, ctx.kkl, ctx.seed, self.hidden, ctx.train)


class MLPObserver(NeuralKKLObserver):
    name = "mlp"

    @classmethod
    def build_stack(cls, members: list[NeuralKKLObserver]) -> MLPStack:
        m0 = members[0]
        return MLPStack([m0.kkl.n_z, *m0.hidden, m0.system.n], len(members))

    def init_member(self, stack, k, gen, out_bias) -> None:  # noqa: ANN001
        stack.init_member(k, gen, out_bias)
