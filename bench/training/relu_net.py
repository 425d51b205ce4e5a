"""Plain ReLU networks x = W_L relu(... relu(W_0 z + b_0) ...) + b_L, stacked on a leading axis.

Every neural method evaluates to such a network; a *stack* holds K networks of one architecture
(shapes ``W_l (K, out, in)``, ``b_l (K, out)``) so that a sweep trains them in one loop.
``weights.npz`` stores one network as float64 arrays ``W0, b0, ..., WL, bL`` (the suite's weights contract).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import torch

Weights = list[tuple[torch.Tensor, torch.Tensor]]


def relu_forward(z: torch.Tensor, weights: Weights, inplace: bool = False) -> torch.Tensor:
    """Apply stacked networks: ``z (K, B, in) -> (K, B, out)``."""
    return relu_activations(z, weights, inplace)[-1]


def relu_activations(z: torch.Tensor, weights: Weights, inplace: bool = False) -> list[torch.Tensor]:
    """The input and every layer's output (after its ReLU; the last one linear), in order.
    ``inplace`` applies each ReLU in the layer's own output (the same numbers, no new tensor)."""
    hs = [z]
    for i, (W, b) in enumerate(weights):
        h = torch.baddbmm(b.unsqueeze(1), hs[-1], W.transpose(1, 2))
        if i < len(weights) - 1:
            h = h.relu_() if inplace else torch.relu(h)
        hs.append(h)
    return hs


def mean_square(r: torch.Tensor) -> torch.Tensor:
    """The mean over samples of ||r_i||^2 for every network, ``r (K, B, n) -> (K,)``: one sum over
    each network's B * n contiguous entries (a sum over an inner axis of n = 3 first costs
    eight times as long)."""
    return r.square().flatten(1).sum(-1).div_(r.shape[1])


def mse_and_grads(z: torch.Tensor, x: torch.Tensor, weights: Weights
                  ) -> tuple[torch.Tensor, list[tuple[torch.Tensor, torch.Tensor]]]:
    """Every network's loss (eq. 10: the mean over the batch of ||x_hat - x||^2), ``(K,)``, and
    the gradient of their sum with respect to each ``W_l, b_l``, by backpropagation written out
    (what autograd computes, without recording a graph; tests/test_wm.py compares the two).
    """
    hs = relu_activations(z, weights, inplace=True)  # the backward pass needs only relu(u) > 0
    L = len(weights)
    r = hs[-1] - x
    loss = mean_square(r)
    g = r * (2.0 / z.shape[1])  # d loss / d x_hat
    grads: list[tuple[torch.Tensor, torch.Tensor]] = [None] * L  # type: ignore[list-item]
    for i in reversed(range(L)):
        grads[i] = (torch.bmm(g.transpose(1, 2), hs[i]), g.sum(1))
        if i > 0:
            g = torch.ops.aten.threshold_backward(torch.bmm(g, weights[i][0]), hs[i], 0.0)
    return loss, grads


def top_singular(V: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """The largest singular value of each ``V[k]`` and its singular vectors: ``sigma (K,)``,
    ``u (K, out)``, ``v (K, in)`` with V v = sigma u. From one symmetric eigendecomposition of
    the smaller Gram matrix (V V^T or V^T V), without gradients; u v^T is the gradient of sigma
    (where the top singular value is simple)."""
    wide = V.shape[-2] < V.shape[-1]
    Vt = V.transpose(-1, -2)
    evals, evecs = torch.linalg.eigh(torch.bmm(V, Vt) if wide else torch.bmm(Vt, V))
    sigma = evals[:, -1].clamp_min(0.0).sqrt()
    top = evecs[:, :, -1]  # u (left) for a wide V, v (right) otherwise
    other = torch.bmm(Vt if wide else V, top.unsqueeze(-1)).squeeze(-1)
    other = other / torch.where(sigma > 0, sigma, 1.0).unsqueeze(-1)
    u, v = (top, other) if wide else (other, top)
    return sigma, u, v


def sigma_max(V: torch.Tensor) -> torch.Tensor:
    """The largest singular value of each ``V[k]``, ``(K,)``, differentiable with the gradient
    u v^T (:func:`top_singular`). The same numbers as ``torch.linalg.matrix_norm(V, ord=2)``
    (tests/test_methods.py), at a third of the cost of an SVD and its backward pass on a stack
    of 8 x 8 weights."""
    return _SigmaMax.apply(V)


class _SigmaMax(torch.autograd.Function):
    @staticmethod
    def forward(ctx, V: torch.Tensor) -> torch.Tensor:  # noqa: ANN001
        sigma, u, v = top_singular(V)
        ctx.save_for_backward(u, v)
        return sigma

    @staticmethod
    @torch.autograd.function.once_differentiable
    def backward(ctx, g: torch.Tensor) -> torch.Tensor:  # noqa: ANN001
        u, v = ctx.saved_tensors
        return g.view(-1, 1, 1) * u.unsqueeze(-1) * v.unsqueeze(-2)


def numpy_forward(z: np.ndarray, weights: list[tuple[np.ndarray, np.ndarray]]) -> np.ndarray:
    """One plain network on ``z (..., in)`` in numpy float64 (as one 2-D product per layer:
    numpy's stacked matmul over (trajectories, steps, in) is about twice as slow)."""
    z = np.asarray(z, dtype=float)
    h = z.reshape(-1, z.shape[-1]) if z.ndim != 2 else z
    for i, (W, b) in enumerate(weights):
        h = h @ W.T
        h += b
        if i < len(weights) - 1:
            np.maximum(h, 0.0, out=h)
    return h.reshape(*z.shape[:-1], h.shape[-1])


def save_weights(path: str | Path, weights: list[tuple[np.ndarray, np.ndarray]]) -> None:
    """Write ``W0, b0, ..., WL, bL`` (float64) to ``path``."""
    arrays = {}
    for i, (W, b) in enumerate(weights):
        arrays[f"W{i}"] = np.asarray(W, dtype=np.float64)
        arrays[f"b{i}"] = np.asarray(b, dtype=np.float64)
    np.savez(path, **arrays)


class WeightsFileError(ValueError):
    """A weights.npz that is missing or not a plain ReLU network."""


def load_weights(path: str | Path) -> list[tuple[np.ndarray, np.ndarray]]:
    """Read a ``weights.npz`` and check that consecutive layers fit together."""
    path = Path(path)
    if not path.is_file():
        raise WeightsFileError(f"{path}: no such file")
    try:
        with np.load(path, allow_pickle=False) as f:
            files = dict(f)
    except Exception as exc:  # numpy raises several types for a non-npz file
        raise WeightsFileError(f"{path}: not a readable .npz file ({type(exc).__name__})") from None
    layers = []
    i = 0
    while f"W{i}" in files:
        if f"b{i}" not in files:
            raise WeightsFileError(f"{path}: W{i} has no bias b{i}")
        W, b = np.asarray(files[f"W{i}"], float), np.asarray(files[f"b{i}"], float)
        if W.ndim != 2 or b.shape != (W.shape[0],):
            raise WeightsFileError(f"{path}: layer {i} has W {W.shape} and b {b.shape}")
        if layers and layers[-1][0].shape[0] != W.shape[1]:
            raise WeightsFileError(f"{path}: W{i} takes {W.shape[1]} inputs, W{i-1} gives "
                                   f"{layers[-1][0].shape[0]}")
        if not (np.all(np.isfinite(W)) and np.all(np.isfinite(b))):
            raise WeightsFileError(f"{path}: layer {i} has non-finite entries")
        layers.append((W, b))
        i += 1
    if not layers or len(files) != 2 * len(layers):
        raise WeightsFileError(f"{path}: expected arrays W0, b0, ..., WL, bL; found {sorted(files)}")
    return layers
