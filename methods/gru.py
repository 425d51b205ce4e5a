"""``gru``: a gated recurrent network over the measured outputs and inputs, (y, u) -> x_hat,
sequence to sequence (Cho et al., *Learning phrase representations using RNN encoder-decoder for
statistical machine translation*, EMNLP 2014; torch's ``nn.GRU``) with a linear readout, trained
on windows of the training trajectories (:mod:`methods.sequence`). One layer of hidden size 8 by default (``method.hidden=[8]``; a list stacks layers): about
the parameters of the suite's 8 x 8 mlp on a one-output system; the hidden size and the window are
chosen by validation (the leaderboard's grid, ``conf/search/gru.yaml``)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, ClassVar

from bench.records import check_widths, setting
from methods.base import BuildContext
from methods.sequence import SequenceConfig, SequenceObserver

if TYPE_CHECKING:
    import torch


@dataclass(frozen=True, kw_only=True)
class GRUConfig(SequenceConfig):
    """``method=gru``: the recurrent network's size, and the window training's keys."""

    name: ClassVar[str] = "gru"
    hidden: list[int] = setting([8], ge=1, doc="the hidden sizes of the stacked GRU layers")

    def check(self, key: str) -> None:
        super().check(key)
        check_widths(f"{key}.hidden", self.hidden)

    def build(self, ctx: BuildContext) -> GRUObserver:
        return GRUObserver(ctx.system, ctx.kkl, ctx.seed, self)


class GRUObserver(SequenceObserver):
    name = "gru"
    cfg: GRUConfig

    def make_model(self, n_in: int, n_out: int) -> torch.nn.Module:
        import torch

        class GRUNet(torch.nn.Module):
            def __init__(self, hidden: list[int]) -> None:
                super().__init__()
                sizes = [n_in, *hidden]
                self.grus = torch.nn.ModuleList(torch.nn.GRU(a, b, batch_first=True)
                                                for a, b in zip(sizes[:-1], sizes[1:]))
                self.readout = torch.nn.Linear(sizes[-1], n_out)

            def forward(self, a: torch.Tensor) -> torch.Tensor:
                for gru in self.grus:
                    a = gru(a)[0]
                return self.readout(a)

        return GRUNet(list(self.cfg.hidden))
