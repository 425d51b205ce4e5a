"""``pon``: the ReLU MLP trained with the product-of-spectral-norms regularizer,
loss + lambda * prod_l ||W_l||_2 (the paper's L_S(theta), eq. 4), lambda = ``method.weight``.

The largest singular values are exact (``torch.linalg.matrix_norm(ord=2)``, differentiated
through the SVD), not a power-iteration estimate.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, ClassVar

import torch

from bench.kkl import KKLFilter
from bench.records import nonneg
from bench.train import TrainConfig
from methods.base import BuildContext, NeuralKKLObserver, NeuralMethodConfig
from methods.mlp import MLPObserver
from methods.relu_net import Weights
from systems.base import System


def product_of_norms(weights: Weights) -> torch.Tensor:
    """prod_l ||W_l||_2 for every network of the stack: ``(K,)``."""
    out = torch.ones(weights[0][0].shape[0], dtype=weights[0][0].dtype)
    for W, _ in weights:
        out = out * torch.linalg.matrix_norm(W, ord=2)
    return out


@dataclass(frozen=True, kw_only=True)
class PONConfig(NeuralMethodConfig):
    """``method=pon``: ``weight`` is lambda of the regularizer."""

    name: ClassVar[str] = "pon"
    weight: float = nonneg(1e-3, "lambda of loss + lambda * prod_l ||W_l||_2")

    def build(self, ctx: BuildContext) -> PONObserver:
        return PONObserver(ctx.system, ctx.kkl, ctx.seed, self.hidden, ctx.train, self.weight)


class PONObserver(MLPObserver):
    name = "pon"

    def __init__(self, system: System, kkl: KKLFilter, seed: int, hidden: list[int],
                 train: TrainConfig, weight: float) -> None:
        super().__init__(system, kkl, seed, hidden, train)
        self.weight = float(weight)

    @classmethod
    def regularizer(cls, members: list[NeuralKKLObserver]):  # noqa: ANN206
        lam = torch.tensor([m.weight for m in members], dtype=torch.float64)  # type: ignore[attr-defined]
        return lambda weights: lam * product_of_norms(weights)

    def hyper(self) -> dict[str, Any]:
        return {"hidden": self.hidden, "weight": self.weight}
