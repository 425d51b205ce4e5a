"""``wm``: the KKL observer with a Wang–Manchester network of prior Lipschitz bound ``gamma``."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np
import torch

from bench.kkl import KKLFilter
from bench.records import positive
from bench.train import TrainConfig
from methods.base import BuildContext, NeuralKKLObserver, NeuralMethodConfig
from methods.lbdn import WangManchesterStack, structural_multipliers
from systems.base import System


@dataclass(frozen=True, kw_only=True)
class WMConfig(NeuralMethodConfig):
    """``method=wm``: ``gamma`` is the prior bound (the YAML sets it to the top-level ``gamma``)."""

    name: ClassVar[str] = "wm"
    gamma: float = positive(doc="prior Lipschitz bound (Definitions 1-2)")

    def build(self, ctx: BuildContext) -> WMObserver:
        return WMObserver(ctx.system, ctx.kkl, ctx.seed, self.hidden, ctx.train, self.gamma)


class WMObserver(NeuralKKLObserver):
    name = "wm"

    def __init__(self, system: System, kkl: KKLFilter, seed: int, hidden: list[int],
                 train: TrainConfig, gamma: float) -> None:
        super().__init__(system, kkl, seed, hidden, train)
        self.gamma = float(gamma)

    @classmethod
    def build_stack(cls, members: list[NeuralKKLObserver]) -> WangManchesterStack:
        m0 = members[0]
        gamma = torch.tensor([m.gamma for m in members], dtype=torch.float64)  # type: ignore[attr-defined]
        return WangManchesterStack(m0.kkl.n_z, m0.hidden, m0.system.n, gamma)

    def init_member(self, stack, k, gen, out_bias) -> None:  # noqa: ANN001
        stack.init_member(k, gen, out_bias)

    def hyper(self) -> dict[str, Any]:
        return {"hidden": self.hidden, "gamma": self.gamma}

    def lipsdp_multipliers(self) -> list[np.ndarray] | None:
        """T_l = gamma Psi_l^2 (methods.lbdn.structural_multipliers) from the trained s_l."""
        if not self.state:
            return None
        s = [self.state[f"s.{i}"] for i in range(len(self.hidden))]
        return structural_multipliers(self.gamma, [np.asarray(si, dtype=np.float64) for si in s])
