"""Training of a stack of K networks of one architecture in one loop.

Each network k has its own data, its own initialization and its own minibatch order (a
``torch.Generator`` per network), so that training the stack gives the same weights as training
each network alone (up to float round-off). The loss of network k is the paper's empirical loss
(eq. 10): the mean over the minibatch of ||x_hat - x||^2; the stack minimizes the sum over k,
whose gradient with respect to network k's parameters is network k's own gradient, and both
optimizers (SGD, Adam) act element-wise, so the stacked step equals K separate steps.

The ``train.*`` keys' record, :class:`bench.training.config.TrainConfig`, lives apart (a run's
config is checked without importing torch) and is importable from here as well.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field

import torch
from torch import nn
from tqdm.auto import tqdm

from bench.training.compiled import compiled
from bench.training.config import TrainConfig
from bench.training.relu_net import Weights, mean_square, mse_and_grads, relu_forward

__all__ = ["StackModel", "TrainConfig", "TrainResult", "make_optimizer", "per_network_mse",
           "train_stack", "written_grads", "zero_failed"]


def written_grads(z: torch.Tensor, x: torch.Tensor, plain: Weights,
                  regularizer: Callable[[Weights], torch.Tensor] | None = None
                  ) -> tuple[torch.Tensor, list[tuple[torch.Tensor, torch.Tensor]], torch.Tensor | None]:
    """The per-network loss (eq. 10), its gradient with respect to the plain weights ``plain``
    (backpropagation written out) and, for a regularizer with ``value_and_grads``, its value
    added to the weights' gradients: a pure function of tensors, compiled under
    ``train.compile=on``."""
    loss, grads = mse_and_grads(z, x, plain)
    penalty = None
    if regularizer is not None:
        penalty, penalty_grads = regularizer.value_and_grads(plain)  # type: ignore[attr-defined]
        grads = [(gW + pW, gb) for (gW, gb), pW in zip(grads, penalty_grads, strict=True)]
    return loss, grads, penalty


class StackModel(nn.Module):
    """A stack of networks: ``explicit()`` gives the plain ReLU weights of all K members.
    ``compile_step`` (``train.compile``) has the step's written-out part compiled."""

    compile_step: bool = False

    def explicit(self) -> Weights:  # pragma: no cover - interface
        raise NotImplementedError

    def loss_and_grads(self, z: torch.Tensor, x: torch.Tensor,
                       regularizer: Callable[[Weights], torch.Tensor] | None = None
                       ) -> tuple[torch.Tensor, torch.Tensor]:
        """One step's per-network loss (eq. 10) and objective (loss + regularizer), ``(K,)``
        each, with the gradient of the summed objective left in every parameter's ``.grad``.
        Autograd records only the map from the parameters to the plain weights (and the
        regularizer): the network's own backward pass over the minibatch is written out
        (:func:`bench.training.relu_net.mse_and_grads`, plus the regularizer's own gradient where it
        has ``value_and_grads``) and the weight gradients are pushed back through that map; the
        same gradients as autograd through everything (tests/test_methods.py). A stack may
        override this with a backward pass written out through its map, too. A
        network whose objective is not finite gets zero gradients (:func:`zero_failed`)."""
        for p in self.parameters():
            p.grad = None
        weights = self.explicit()  # recomputed every step: never a stale weight
        written = hasattr(regularizer, "value_and_grads")  # its gradient written out, too
        with torch.no_grad():
            plain = [(W.detach(), b.detach()) for W, b in weights]
            grads_of = compiled(written_grads) if self.compile_step else written_grads
            loss, grads, penalty = grads_of(z, x, plain, regularizer if written else None)
        if regularizer is not None and not written:
            penalty = regularizer(weights)  # recorded by autograd
        objective = loss if penalty is None else loss + penalty.detach()
        finite = torch.isfinite(objective)
        if finite.any():
            outputs: list[torch.Tensor] = []
            output_grads: list[torch.Tensor | None] = []
            for t, g in zip((t for layer in weights for t in layer), (g for layer in grads for g in layer)):
                if t.grad_fn is None:  # a parameter itself (an MLP's weights, every bias)
                    t.grad = g
                else:
                    outputs.append(t)
                    output_grads.append(g)
            if penalty is not None and not written:
                outputs.append(penalty.where(finite, 0.0).sum())
                output_grads.append(None)
            if outputs:
                torch.autograd.backward(outputs, output_grads)
            if not finite.all():  # after the backward pass, where a failed network's NaNs stay
                zero_failed(self.parameters(), finite)  # in its own slice: the others train on
        return loss, objective

    def explicit_autograd(self) -> Weights:
        """:meth:`explicit` by plain torch operations, for :meth:`autograd_loss_and_grads`; a
        stack whose ``explicit`` has a hand-written adjoint overrides this with the plain map."""
        return self.explicit()

    def autograd_loss_and_grads(self, z: torch.Tensor, x: torch.Tensor,
                                regularizer: Callable[[Weights], torch.Tensor] | None = None
                                ) -> tuple[torch.Tensor, torch.Tensor]:
        """:meth:`loss_and_grads` by autograd through everything (``train.backprop=autograd``):
        the reference the written-out passes are tested against, and all a new design needs."""
        for p in self.parameters():
            p.grad = None
        weights = self.explicit_autograd()
        loss = per_network_mse(weights, z, x)
        objective = loss if regularizer is None else loss + regularizer(weights)
        finite = torch.isfinite(objective)
        if finite.any():
            objective.where(finite, 0.0).sum().backward()
            if not finite.all():
                zero_failed(self.parameters(), finite)
        return loss.detach(), objective.detach()


def zero_failed(params: Iterable[torch.Tensor], finite: torch.Tensor) -> None:
    """Zero the gradients of the networks (leading axis of every stacked parameter) whose loss is
    not finite, so that one diverging network neither stops nor touches the rest of its stack."""
    bad = ~finite
    for p in params:
        if p.grad is not None:
            p.grad[bad] = 0.0


@dataclass
class TrainResult:
    """Per-network final losses (full training and validation sets), per-epoch history."""

    train_mse: torch.Tensor  # (K,)
    val_mse: torch.Tensor  # (K,)
    history: list[dict[str, list[float]]]
    seconds: float
    failed: list[str | None] = field(default_factory=list)  # per network: why it stopped, or None


def per_network_mse(weights: Weights, z: torch.Tensor, x: torch.Tensor) -> torch.Tensor:
    """Mean over samples of ||x_hat - x||^2 for every network: ``(K,)``. Without autograd
    (validation) the same numbers are computed in place, allocating one tensor per layer."""
    if not torch.is_grad_enabled():
        return mean_square(relu_forward(z, weights, inplace=True).sub_(x))
    return mean_square(relu_forward(z, weights) - x)


def make_optimizer(params: list[nn.Parameter], cfg: TrainConfig) -> torch.optim.Optimizer:
    """SGD or Adam over all parameters of the stack: one fused update kernel where this torch
    has one for the CPU, else the multi-tensor (foreach) implementation; both element-wise."""
    kinds = {"sgd": torch.optim.SGD, "adam": torch.optim.Adam}
    if cfg.optimizer not in kinds:
        raise ValueError(f"train.optimizer: unknown optimizer {cfg.optimizer!r}; allowed: sgd, adam")
    try:
        return kinds[cfg.optimizer](params, lr=cfg.lr, fused=True)
    except (RuntimeError, TypeError):  # torch without a fused CPU kernel
        return kinds[cfg.optimizer](params, lr=cfg.lr, foreach=True)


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
    offsets = (torch.arange(K) * m).unsqueeze(1)  # row k of the flattened (K * m, .) data
    z_flat, x_flat = z_train.reshape(K * m, -1), x_train.reshape(K * m, -1)
    sizes = torch.tensor([min(cfg.batch_size, m - i) for i in range(0, m, cfg.batch_size)],
                         dtype=torch.float64).unsqueeze(1)  # samples per minibatch
    train_hist, val_hist = [], []
    failed: list[str | None] = [None] * K
    if cfg.backprop not in ("manual", "autograd"):
        raise ValueError(f"train.backprop: unknown value {cfg.backprop!r}; allowed: manual, autograd")
    if cfg.compile not in ("off", "on"):
        raise ValueError(f"train.compile: unknown value {cfg.compile!r}; allowed: off, on")
    model.compile_step = cfg.compile == "on"
    step = model.loss_and_grads if cfg.backprop == "manual" else model.autograd_loss_and_grads
    bar = tqdm(range(cfg.epochs), desc=desc, disable=None if progress else True, leave=False, mininterval=0.5)
    for _epoch in bar:
        perm = torch.stack([torch.randperm(m, generator=g) for g in gens])  # (K, m)
        rows = (perm + offsets).view(-1)  # one gather per epoch and tensor
        z_perm = z_flat.index_select(0, rows).view(K, m, -1)
        x_perm = x_flat.index_select(0, rows).view(K, m, -1)
        losses, objectives = [], []
        for start_i in range(0, m, cfg.batch_size):
            zb = z_perm[:, start_i : start_i + cfg.batch_size]
            xb = x_perm[:, start_i : start_i + cfg.batch_size]
            loss_k, objective = step(zb, xb, regularizer)
            opt.step()  # (a non-finite objective is caught at the end of the epoch)
            losses.append(loss_k)
            objectives.append(objective)
        if not torch.isfinite(torch.stack(objectives)).all():
            # A network whose objective (its loss, plus pon's regularizer) is not finite has
            # failed, as in the step's masking; the others train on (every update is per
            # network, so its NaNs stay in its own slice of the stack).
            bad = ~torch.isfinite(torch.stack(objectives)).all(0)
            loss_bad = ~torch.isfinite(torch.stack(losses)).all(0)
            for k in torch.nonzero(bad).flatten().tolist():
                what = "loss" if loss_bad[k] else "objective (loss + regularizer)"
                failed[k] = failed[k] or f"non-finite training {what} at epoch {_epoch}"
            if all(failed):
                raise FloatingPointError(f"non-finite training loss at epoch {_epoch}")
        epoch_loss = (torch.stack(losses) * sizes).sum(0) / m  # (K,): the mean over the epoch
        if sched is not None:
            sched.step()
        with torch.no_grad():
            val = per_network_mse(model.explicit(), z_val, x_val)
        train_hist.append(epoch_loss)
        val_hist.append(val)
        if progress:
            bar.set_postfix(train=f"{float(epoch_loss.mean()):.4g}", val=f"{float(val.mean()):.4g}")
    tr = torch.stack(train_hist).T.tolist() if train_hist else [[] for _ in range(K)]
    va = torch.stack(val_hist).T.tolist() if val_hist else [[] for _ in range(K)]
    history = [{"train": tr[k], "val": va[k]} for k in range(K)]
    with torch.no_grad():
        weights = model.explicit()
        train_mse = per_network_mse(weights, z_train, x_train)
        val_mse = per_network_mse(weights, z_val, x_val)
    return TrainResult(train_mse, val_mse, history, time.perf_counter() - start, failed)
