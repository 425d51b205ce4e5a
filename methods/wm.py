"""``wm``: the KKL observer with a Wang–Manchester network of prior Lipschitz bound ``gamma``."""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, ClassVar, Literal

import numpy as np

from bench.records import positive, setting
from methods.base import BoundedKKLObserver, BuildContext, NeuralKKLObserver, NeuralMethodConfig

if TYPE_CHECKING:
    from methods.lbdn import WangManchesterStack


@dataclass(frozen=True, kw_only=True)
class WMConfig(NeuralMethodConfig):
    """``method=wm``: ``gamma`` is the prior bound (the YAML sets it to the top-level ``gamma``)."""

    name: ClassVar[str] = "wm"
    gamma: float = positive(doc="prior Lipschitz bound (Definitions 1-2)")
    init: Literal["glorot", "unit_gain"] = setting(
        "glorot", doc="initialization: Glorot-normal direct parameters (RobustNeuralNetworks.jl's; the "
        "initial map's gain grows with gamma), or the same draw with the output layer's Y divided by "
        "max(gamma, 1) (an initial gain independent of gamma)")

    def build(self, ctx: BuildContext) -> WMObserver:
        observer = WMObserver(ctx.system, ctx.kkl, ctx.seed, self.hidden, ctx.train, self.gamma)
        observer.init = self.init
        return observer


class WMObserver(BoundedKKLObserver):
    name = "wm"

    @classmethod
    def build_stack(cls, members: list[NeuralKKLObserver]) -> WangManchesterStack:
        from methods.lbdn import WangManchesterStack  # (torch: not needed to check a config)

        m0 = members[0]
        return WangManchesterStack(m0.kkl.n_z, m0.hidden, m0.system.n, cls.gammas(members))

    init = "glorot"  # method.init

    def init_member(self, stack, k, gen, out_bias) -> None:  # noqa: ANN001
        # unit_gain: x = sqrt(gamma) N_L h_L with h_L of size ~sqrt(gamma) |z| and N_L ~ Y_L
        # for a small Y_L (the Cayley transform), so Y_L / gamma keeps the initial gain O(1).
        stack.init_member(k, gen, out_bias, output_scale=1.0 / max(self.gamma, 1.0) if self.init == "unit_gain" else 1.0)

    def lipsdp_log_multipliers(self) -> list[np.ndarray] | None:
        """log T_l = log gamma + 2 s_l (methods.lbdn.structural_log_multipliers), the trained s_l.
        With ``method.scale_states`` the saved network is diag(std) f + mean, f the WM network:
        its LMI holds at rho = c^2 gamma^2 with T_l times c^2, c = max std (the LMI is linear in
        (rho, T) and W_L^T diag(std)^2 W_L <= c^2 W_L^T W_L), so log T_l gains 2 log c."""
        if not self.state:
            return None
        from methods.lbdn import structural_log_multipliers

        s = [self.state[f"s.{i}"] for i in range(len(self.hidden))]
        logs = structural_log_multipliers(self.gamma, [np.asarray(si, dtype=np.float64) for si in s])
        if "out_scale" in self.state:
            c = float(np.max(np.asarray(self.state["out_scale"], dtype=np.float64)))
            logs = [lt + 2.0 * np.log(c) for lt in logs]
        return logs
