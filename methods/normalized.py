"""Stacks of ReLU networks whose Lipschitz bound ``gamma`` holds by construction: every weight is
a normalized free matrix, W_l = c_l N(V_l) with ||N(V_l)||_2 <= 1 and prod_l c_l = gamma, so
||f||_Lip <= prod_l ||W_l||_2 <= gamma (ReLU is 1-Lipschitz). The designs ``sn``, ``orth`` and
``aol`` differ only in the normalization N and in where gamma goes:

- ``split="even"``: c_l = gamma^(1/L) on each of the L linear layers (``sn``);
- ``split="input"``: c_0 = gamma, the other layers 1-Lipschitz, i.e. x = f(gamma z) (``orth``, ``aol``).

With free biases and a positively homogeneous ReLU both splits give the same set of functions
(scaling a layer and its bias by a and the next layer by 1/a changes nothing); they differ in the
parametrization the optimizer sees.

The exported ``weights.npz`` is the explicit network itself (``explicit()``), the same tensors the
training step uses, so it reproduces the method's forward pass exactly.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import ClassVar, Literal

import torch
from torch import nn

from bench.records import positive
from bench.train import StackModel
from methods.base import BoundedKKLObserver, BuildContext, NeuralKKLObserver, NeuralMethodConfig
from methods.relu_net import Weights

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


class NormalizedObserver(BoundedKKLObserver):
    """The KKL observer of a design in this module: a subclass names its normalization
    (``normalize``), where gamma goes (``split``) and its initialization (``init_weights``,
    ``init_biases``)."""

    normalize: ClassVar[Normalizer]
    split: ClassVar[Literal["even", "input"]]
    init_weights: ClassVar[Literal["linear", "orthogonal"]] = "linear"
    init_biases: ClassVar[Literal["linear", "zero"]] = "linear"

    @classmethod
    def build_stack(cls, members: list[NeuralKKLObserver]) -> NormalizedStack:
        m0 = members[0]
        return NormalizedStack([m0.kkl.n_z, *m0.hidden, m0.system.n], cls.gammas(members), cls.normalize,
                               cls.split)

    def init_member(self, stack, k, gen, out_bias) -> None:  # noqa: ANN001
        stack.init_member(k, gen, out_bias, self.init_weights, self.init_biases)


@dataclass(frozen=True, kw_only=True)
class NormalizedConfig(NeuralMethodConfig):
    """``method.gamma`` is the prior bound (each design's YAML sets it to the top-level ``gamma``)."""

    observer: ClassVar[type[NormalizedObserver]]
    gamma: float = positive(doc="prior Lipschitz bound, by construction")

    def build(self, ctx: BuildContext) -> NormalizedObserver:
        return self.observer(ctx.system, ctx.kkl, ctx.seed, self.hidden, ctx.train, self.gamma)
