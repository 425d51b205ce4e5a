"""``wm``: the KKL observer with a Wang–Manchester network of prior Lipschitz bound ``gamma``."""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from bench.records import positive
from methods.base import BoundedKKLObserver, BuildContext, NeuralKKLObserver, NeuralMethodConfig
from methods.lbdn import WangManchesterStack, structural_log_multipliers


@dataclass(frozen=True, kw_only=True)
class WMConfig(NeuralMethodConfig):
    """``method=wm``: ``gamma`` is the prior bound (the YAML sets it to the top-level ``gamma``)."""

    name: ClassVar[str] = "wm"
    gamma: float = positive(doc="prior Lipschitz bound (Definitions 1-2)")

    def build(self, ctx: BuildContext) -> WMObserver:
        return WMObserver(ctx.system, ctx.kkl, ctx.seed, self.hidden, ctx.train, self.gamma)


class WMObserver(BoundedKKLObserver):
    name = "wm"

    @classmethod
    def build_stack(cls, members: list[NeuralKKLObserver]) -> WangManchesterStack:
        m0 = members[0]
        return WangManchesterStack(m0.kkl.n_z, m0.hidden, m0.system.n, cls.gammas(members))

    def init_member(self, stack, k, gen, out_bias) -> None:  # noqa: ANN001
        stack.init_member(k, gen, out_bias)

    def lipsdp_log_multipliers(self) -> list[np.ndarray] | None:
        """log T_l = log gamma + 2 s_l (methods.lbdn.structural_log_multipliers), the trained s_l."""
        if not self.state:
            return None
        s = [self.state[f"s.{i}"] for i in range(len(self.hidden))]
        return structural_log_multipliers(self.gamma, [np.asarray(si, dtype=np.float64) for si in s])
