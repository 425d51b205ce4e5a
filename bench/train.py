"""Training of a stack of K networks of one architecture in one loop.

Each network k has its own data, its own initialization and its own minibatch order (a
``torch.Generator`` per network), so that training the stack gives the same weights as training
each network alone (up to float round-off). The loss of network k is the paper's empirical loss
(eq. 10): the mean over the minibatch of ||x_hat - x||^2; the stack minimizes the sum over k,
whose gradient with respect to network k's parameters is network k's own gradient, and both
optimizers (SGD, Adam) act element-wise, so the stacked step equals K separate steps.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass

import torch
from torch import nn
from tqdm.auto import tqdm

from methods.relu_net import Weights, relu_forward


@dataclass(frozen=True)
class TrainConfig:
    """The ``train.*`` keys. ``schedule`` is ``none`` or ``cosine`` (annealed to lr * lr_final)."""

    optimizer: str = "adam"
    lr: float = 1e-2
    epochs: int = 300
    batch_size: int = 64
    schedule: str = "cosine"
    lr_final: float = 0.01


class StackModel(nn.Module):
    """A stack of networks: ``explicit()`` gives the plain ReLU weights of all K members."""

    def explicit(self) -> Weights:  # pragma: no cover - interface
        raise NotImplementedError


@dataclass
class TrainResult:
    """Per-network final losses (full training and validation sets), per-epoch history."""

    train_mse: torch.Tensor  # (K,)
    val_mse: torch.Tensor  # (K,)
    history: list[dict[str, list[float]]]
    seconds: float


def per_network_mse(weights: Weights, z: torch.Tensor, x: torch.Tensor) -> torch.Tensor:
    """Mean over samples of ||x_hat - x||^2 for every network: ``(K,)``."""
    return (relu_forward(z, weights) - x).pow(2).sum(-1).mean(-1)


def make_optimizer(params: list[nn.Parameter], cfg: TrainConfig) -> torch.optim.Optimizer:
    if cfg.optimizer == "sgd":
        return torch.optim.SGD(params, lr=cfg.lr, foreach=True)
    if cfg.optimizer == "adam":
        return torch.optim.Adam(params, lr=cfg.lr, foreach=True)
    raise ValueError(f"train.optimizer: unknown optimizer {cfg.optimizer!r}; allowed: sgd, adam")


def train_stack(
    model: StackModel,
    z_train: torch.Tensor,
    x_train: torch.Tensor,
    z_val: torch.Tensor,
    x_val: torch.Tensor,
    cfg: TrainConfig,
    batch_seeds: list[int],
    regularizer: Callable[[Weights], torch.Tensor] | None = None,
    progress: bool = True,
    desc: str = "train",
) -> TrainResult:
    """Train all K networks of ``model`` on their own data ``z_train (K, m, n_z)`` etc.

    ``regularizer(weights) -> (K,)`` is added to each network's loss (pon's lambda * prod ||W||).
    """
    start = time.perf_counter()
    K, m, _ = z_train.shape
    gens = [torch.Generator().manual_seed(int(s)) for s in batch_seeds]
    opt = make_optimizer(list(model.parameters()), cfg)
    sched = None
    if cfg.schedule == "cosine":
        sched = torch.optim.lr_scheduler.CosineAnnealingLR(
            opt, T_max=cfg.epochs, eta_min=cfg.lr * cfg.lr_final
        )
    rows = torch.arange(K).unsqueeze(1)
    history: list[dict[str, list[float]]] = [{"train": [], "val": []} for _ in range(K)]
    bar = tqdm(range(cfg.epochs), desc=desc, disable=None if progress else True, leave=False, mininterval=0.5)
    for _epoch in bar:
        perm = torch.stack([torch.randperm(m, generator=g) for g in gens])  # (K, m)
        z_perm, x_perm = z_train[rows, perm], x_train[rows, perm]  # one gather per epoch
        epoch_loss = torch.zeros(K, dtype=torch.float64)
        for start_i in range(0, m, cfg.batch_size):
            zb = z_perm[:, start_i : start_i + cfg.batch_size]
            xb = x_perm[:, start_i : start_i + cfg.batch_size]
            weights = model.explicit()  # recomputed every step: never a stale weight
            loss_k = (relu_forward(zb, weights) - xb).pow(2).sum(-1).mean(-1)
            objective = loss_k
            if regularizer is not None:
                objective = objective + regularizer(weights)
            opt.zero_grad(set_to_none=True)
            if not torch.isfinite(objective).all():
                raise FloatingPointError(f"non-finite training loss at epoch {_epoch}")
            objective.sum().backward()
            opt.step()
            epoch_loss += loss_k.detach() * zb.shape[1]
        if sched is not None:
            sched.step()
        with torch.no_grad():
            val = per_network_mse(model.explicit(), z_val, x_val)
        for k in range(K):
            history[k]["train"].append(float(epoch_loss[k] / m))
            history[k]["val"].append(float(val[k]))
        if progress:
            bar.set_postfix(train=f"{float(epoch_loss.mean() / m):.4g}", val=f"{float(val.mean()):.4g}")
    with torch.no_grad():
        weights = model.explicit()
        train_mse = per_network_mse(weights, z_train, x_train)
        val_mse = per_network_mse(weights, z_val, x_val)
    return TrainResult(train_mse, val_mse, history, time.perf_counter() - start)
