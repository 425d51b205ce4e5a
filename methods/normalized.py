"""Stacks of ReLU networks whose Lipschitz bound ``gamma`` holds by construction: every weight is
a normalized free matrix, W_l = c_l N(V_l) with ||N(V_l)||_2 <= 1 and prod_l c_l = gamma, so
||f||_Lip <= prod_l ||W_l||_2 <= gamma (ReLU is 1-Lipschitz). The designs ``sn``, ``orth`` and
``aol`` differ only in the normalization N and in where gamma goes:

- ``split="even"``: c_l = gamma^(1/L) on each of the L linear layers (``sn``);
- ``split="input"``: c_0 = gamma, the other layers 1-Lipschitz, i.e. x = f(gamma z) (``orth``, ``aol``).

With free biases and a positively homogeneous ReLU both splits give the same set of functions
(scaling a layer and its bias by a and the next layer by 1/a changes nothing); they differ in the
parametrization the optimizer sees.

The stack is :class:`methods.normalized_stack.NormalizedStack` (torch, apart from the records).
The exported ``weights.npz`` is the explicit network itself (``explicit()``), the same tensors the
training step uses, so it reproduces the method's forward pass exactly.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, ClassVar, Literal

from bench.records import positive
from methods.base import BoundedKKLObserver, BuildContext, NeuralKKLObserver, NeuralMethodConfig

if TYPE_CHECKING:
    from methods.normalized_stack import NormalizedStack, Normalizer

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
        from methods.normalized_stack import NormalizedStack  # (torch: not needed to check a config)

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
