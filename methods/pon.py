"""``pon``: the ReLU MLP trained with the product-of-spectral-norms regularizer,
loss + lambda * prod_l ||W_l||_2 (the paper's L_S(theta), eq. 4), lambda = ``method.weight``.

The largest singular values are exact (:func:`bench.training.relu_net.top_singular`, the numbers of
``torch.linalg.matrix_norm(ord=2)``), not a power-iteration estimate; the regularizer's gradient
is written out (:meth:`ProductOfNorms.value_and_grads`) and checked against autograd through
``matrix_norm``'s SVD (:func:`product_of_norms`).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, ClassVar

from bench.data.kkl import KKLFilter
from bench.records import nonneg
from bench.training.config import TrainConfig
from methods.base import BuildContext, NeuralKKLObserver, NeuralMethodConfig
from methods.mlp import MLPObserver
from systems.base import System

if TYPE_CHECKING:
    import torch

    from bench.training.relu_net import Weights

# torch is imported where it is used: the record is what a run's config is checked with, before
# torch is imported.


def product_of_norms(weights: Weights) -> torch.Tensor:
    """prod_l ||W_l||_2 for every network of the stack: ``(K,)``, differentiable by autograd
    (through the SVD): the reference for :meth:`ProductOfNorms.value_and_grads`."""
    import torch

    out = torch.ones(weights[0][0].shape[0], dtype=weights[0][0].dtype)
    for W, _ in weights:
        out = out * torch.linalg.matrix_norm(W, ord=2)
    return out


class ProductOfNorms:
    """The regularizer lambda_k * prod_l ||W_l||_2 of a stack (``lam (K,)``): called, by autograd;
    :meth:`value_and_grads` with its gradient written out, which the training step uses."""

    def __init__(self, lam: torch.Tensor) -> None:
        self.lam = lam

    def __call__(self, weights: Weights) -> torch.Tensor:
        return self.lam * product_of_norms(weights)

    def value_and_grads(self, weights: Weights) -> tuple[torch.Tensor, list[torch.Tensor]]:
        """The value ``(K,)`` and its gradient with respect to every W_l: with sigma_l u_l v_l^T
        the top singular triple of W_l, d/dW_l = lambda prod_{j != l} sigma_j u_l v_l^T."""
        import torch

        from bench.training.relu_net import top_singular

        triples = [top_singular(W) for W, _ in weights]
        sigmas = torch.stack([sigma for sigma, _, _ in triples])  # (L, K)
        grads = []
        for i, (_, u, v) in enumerate(triples):
            others = self.lam * torch.cat([sigmas[:i], sigmas[i + 1:]]).prod(0)
            grads.append(others.view(-1, 1, 1) * u.unsqueeze(-1) * v.unsqueeze(-2))
        return self.lam * sigmas.prod(0), grads


@dataclass(frozen=True, kw_only=True)
class PONConfig(NeuralMethodConfig):
    """``method=pon``: ``weight`` is lambda of the regularizer."""

    name: ClassVar[str] = "pon"
    # A training step's cost per network relative to wm's, for balancing the batched sweep's
    # stacks over the processes (the step times of ``python benchmarks/perf.py --only steps``):
    # set high, so that pon's stacks start earlier.
    train_cost: ClassVar[float] = 1.5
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
        import torch

        return ProductOfNorms(torch.tensor([m.weight for m in members], dtype=torch.float64))  # type: ignore[attr-defined]

    def hyper(self) -> dict[str, Any]:
        return {"hidden": self.hidden, "weight": self.weight}
