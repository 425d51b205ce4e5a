"""``mlp``: the KKL observer with an unconstrained ReLU MLP (the same widths as wm)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, ClassVar

from methods.base import BuildContext, NeuralKKLObserver, NeuralMethodConfig

if TYPE_CHECKING:
    from methods.mlp_stack import MLPStack


@dataclass(frozen=True, kw_only=True)
class MLPConfig(NeuralMethodConfig):
    """``method=mlp``: only the widths."""

    name: ClassVar[str] = "mlp"
    # A training step's cost per network relative to wm's, for balancing the batched sweep's
    # stacks over the processes (the step times of ``python benchmarks/perf.py --only steps``).
    train_cost: ClassVar[float] = 0.5

    def build(self, ctx: BuildContext) -> MLPObserver:
        return MLPObserver(ctx.system, ctx.kkl, ctx.seed, self.hidden, ctx.train)


class MLPObserver(NeuralKKLObserver):
    name = "mlp"

    @classmethod
    def build_stack(cls, members: list[NeuralKKLObserver]) -> MLPStack:
        from methods.mlp_stack import MLPStack  # (torch: not needed to check a config)

        m0 = members[0]
        return MLPStack([m0.kkl.n_z, *m0.hidden, m0.system.n], len(members))

    def init_member(self, stack, k, gen, out_bias) -> None:  # noqa: ANN001
        stack.init_member(k, gen, out_bias)
