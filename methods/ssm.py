"""``ssm``: a stack of diagonal linear recurrences over the measured outputs and inputs,
(y, u) -> x_hat, after the linear recurrent unit (Orvieto et al., *Resurrecting recurrent neural
networks for long sequences*, ICML 2023) and S4D's diagonal state spaces (Gu et al., NeurIPS 2022),
written in torch and trained on windows of the training trajectories (:mod:`methods.sequence`).

Each layer maps its input sequence v_k (``width`` channels) through a complex diagonal recurrence
of ``state`` modes, h_k = lambda * h_{k-1} + gamma * (B v_k), with
lambda = exp(-exp(nu) + i theta), so |lambda| < 1 for every value of the parameters (stable by
construction) and gamma = sqrt(1 - |lambda|^2) (the LRU's normalization); its output
Re(C h_k) + D v_k goes through a GELU and a linear mixing of the channels, added to v_k (a
residual). A linear encoder before the stack and a linear readout after it. The recurrence is
linear in time, so it runs in parallel over the time axis: h = the convolution of B v with the
kernel lambda^k, computed by FFT. Initialization as the LRU's: |lambda| uniform in [0.9, 0.999],
the phase uniform in [0, pi]."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING, ClassVar

from bench.records import at_least
from methods.base import BuildContext
from methods.sequence import SequenceConfig, SequenceObserver

if TYPE_CHECKING:
    import torch


@dataclass(frozen=True, kw_only=True)
class SSMConfig(SequenceConfig):
    """``method=ssm``: the stack's sizes, and the window training's keys."""

    name: ClassVar[str] = "ssm"
    width: int = at_least(1, 8, "channels between the layers")
    state: int = at_least(1, 4, "complex modes of each layer's diagonal recurrence")
    layers: int = at_least(1, 2, "stacked recurrent layers")

    def build(self, ctx: BuildContext) -> SSMObserver:
        return SSMObserver(ctx.system, ctx.kkl, ctx.seed, self)


def diagonal_recurrence(v: torch.Tensor, log_lam: torch.Tensor) -> torch.Tensor:
    """h_k = lambda h_{k-1} + v_k from h_{-1} = 0, for v ``(B, T, N)`` complex and lambda =
    exp(log_lam) ``(N,)``: the causal convolution of v with lambda^k, by FFT over the time axis."""
    import torch

    T = v.shape[1]
    k = torch.arange(T, dtype=torch.float32)
    kernel = torch.exp(k[:, None] * log_lam[None])  # (T, N)
    n = 2 * T
    h = torch.fft.ifft(torch.fft.fft(v, n=n, dim=1) * torch.fft.fft(kernel, n=n, dim=0)[None], dim=1)
    return h[:, :T]


class SSMObserver(SequenceObserver):
    name = "ssm"
    cfg: SSMConfig

    def make_model(self, n_in: int, n_out: int) -> torch.nn.Module:
        import torch

        class Layer(torch.nn.Module):
            def __init__(self, width: int, state: int) -> None:
                super().__init__()
                radius = torch.empty(state).uniform_(0.9, 0.999)
                self.nu = torch.nn.Parameter(torch.log(-torch.log(radius)))
                self.theta = torch.nn.Parameter(torch.empty(state).uniform_(0.0, math.pi))
                self.B = torch.nn.Parameter(torch.randn(2, state, width) / math.sqrt(2 * width))
                self.C = torch.nn.Parameter(torch.randn(2, width, state) / math.sqrt(state))
                self.D = torch.nn.Parameter(torch.randn(width))
                self.mix = torch.nn.Linear(width, width)

            def forward(self, v: torch.Tensor) -> torch.Tensor:
                log_lam = torch.complex(-torch.exp(self.nu), self.theta)
                gamma = torch.sqrt(1.0 - torch.exp(-2.0 * torch.exp(self.nu)))
                B = torch.complex(self.B[0], self.B[1]) * gamma[:, None]
                h = diagonal_recurrence(v.to(torch.complex64) @ B.T, log_lam)
                out = (h @ torch.complex(self.C[0], self.C[1]).T).real + v * self.D
                return v + self.mix(torch.nn.functional.gelu(out))

        class SSMNet(torch.nn.Module):
            def __init__(self, width: int, state: int, layers: int) -> None:
                super().__init__()
                self.encoder = torch.nn.Linear(n_in, width)
                self.layers = torch.nn.ModuleList(Layer(width, state) for _ in range(layers))
                self.readout = torch.nn.Linear(width, n_out)

            def forward(self, a: torch.Tensor) -> torch.Tensor:
                v = self.encoder(a)
                for layer in self.layers:
                    v = layer(v)
                return self.readout(v)

        return SSMNet(self.cfg.width, self.cfg.state, self.cfg.layers)
