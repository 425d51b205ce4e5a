"""``orth``: orthogonal layers. Every weight is spectrally normalized and then Bjorck-
orthonormalized, W <- (1 + beta) W - beta W W^T W (Anil et al., ICML 2019), as deel-torchlip's
``SpectralLinear``: all singular values near 1, none above (the iteration maps [0, 1] into
itself), so every layer is 1-Lipschitz; gamma is applied at the input, x = f(gamma z).

deel-torchlip's ``bjorck_normalization`` works on one 2-D weight and stops when the whole
matrix has converged; the suite trains stacks ``(K, out, in)``. :func:`bjorck` is the same
iteration batched, with the library's constants (beta = 0.5, at most 15 iterations, stop when
||W_next - W||_F < 1e-3, the cubic term's gradient cut after the first 4 iterations) and its
stopping rule per network, so that a network's weights do not depend on the stack it is in;
the spectral normalization before it is exact (:func:`methods.sn.spectral_normalize`) where
the library's layer uses power iteration. tests/test_designs.py checks :func:`bjorck` against
the library on the same parameters, values and gradients.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, ClassVar

from methods.normalized import NormalizedConfig, NormalizedObserver
from methods.sn import spectral_normalize

if TYPE_CHECKING:
    import torch

BETA, EPS, MAXITER, DETACH_AFTER = 0.5, 1e-3, 15, 4  # deel.torchlip.normalizers' defaults


def bjorck(W: torch.Tensor, beta: float = BETA, eps: float = EPS, maxiter: int = MAXITER,
           detach_after: int = DETACH_AFTER) -> torch.Tensor:
    """Bjorck orthonormalization of each ``W[k]`` of ``(K, out, in)``, each network stopping
    on its own."""
    import torch  # (here: the record below is checked before torch is imported)

    tall = W.shape[-2] > W.shape[-1]
    active = torch.ones(W.shape[0], dtype=torch.bool)
    for it in range(maxiter):
        A, B = (W, W) if it < detach_after else (W.detach(), W.detach())
        Wt = A.transpose(-1, -2)
        # (1 + beta) W - beta W (W^T W), or - beta (W W^T) W for a wide W, in one kernel
        new = (torch.baddbmm(W, A, torch.bmm(Wt, B), beta=1.0 + beta, alpha=-beta) if tall
               else torch.baddbmm(W, torch.bmm(A, Wt), B, beta=1.0 + beta, alpha=-beta))
        change = torch.linalg.matrix_norm((new - W).detach())
        W = new if bool(active.all()) else torch.where(active.view(-1, 1, 1), new, W)
        active = active & (change >= eps)
        if not bool(active.any()):
            break
    return W


def orthonormalize(V: torch.Tensor) -> torch.Tensor:
    return bjorck(spectral_normalize(V))


class OrthObserver(NormalizedObserver):
    name = "orth"
    normalize = staticmethod(orthonormalize)
    split = "input"
    init_weights = "orthogonal"  # deel-torchlip's SpectralLinear: orthogonal weights, zero biases
    init_biases = "zero"


@dataclass(frozen=True, kw_only=True)
class OrthConfig(NormalizedConfig):
    """``method=orth``: ``gamma`` is the prior bound, applied at the input."""

    name: ClassVar[str] = "orth"
    observer: ClassVar[type[NormalizedObserver]] = OrthObserver
    # A training step's cost per network relative to wm's, for scheduling the batched sweep's
    # stacks longest first (the designs study measured 0.54 s per network against wm's 0.24 s).
    train_cost: ClassVar[float] = 2.3
