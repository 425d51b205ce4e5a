"""The paper's generalization bound (Theorem 1) and the constants it needs, from data.

R_S(theta) < R_hat_S(theta) + (L_S L_T + 1)^2 Delta(h, sigma, alpha, eps), with (eq. 23)

    Delta = D^2 sqrt(ln(4/alpha) / (2m)) + h^2 s^2 / (1 - alpha/2)
            + (D + 2 eps) h s / sqrt(1 - alpha/2) + (D + eps) eps,

where s is the white-noise intensity's square root. Our sigma is the per-sample standard deviation
at the grid step dt, so s = sigma * sqrt(dt) (the white noise of intensity sigma^2 dt).

``bound`` transcribes eq. (23) as printed. The paper's derivation has two slips, corrected in
:func:`delta_term_corrected` (``bound_corrected``; docs/theorem1.md derives it): Markov's
inequality at confidence 1 - alpha/2 gives E / (alpha/2), not E / (1 - alpha/2); and the square
(|x - S(z)| + L_S u)^2, u = |v| + eps, has the cross term 2 |x - S(z)| L_S u, whose factor 2 is
lost, so (D + 2 eps) |v| + (D + eps) eps becomes 2 (D + eps) |v| + (2 D + eps) eps:

    Delta_c = D^2 sqrt(ln(4/alpha) / (2m)) + h^2 s^2 / (alpha/2)
              + 2 (D + eps) h s / sqrt(alpha/2) + (2 D + eps) eps.

Neither is a 1 - alpha statement about a network trained on the samples it averages over
(docs/theorem1.md). ``bound_heldout`` is one (:func:`heldout_bound`): Hoeffding's inequality over
the per-trajectory losses of the test trajectories, which are independent of each other and of
the trained network, each truncated at a range fixed before they are drawn (from the training
sample and the certified constant, :func:`loss_range`): a statement about the expected truncated
loss, which equals the expected loss wherever the test states and filter states stay within the
training sample's norms.
"""

from __future__ import annotations

import math

import numpy as np


def immersion_lipschitz(z_clean: np.ndarray, x: np.ndarray, chunk: int = 256) -> float:
    """lip_T: max over sample pairs of ||z_i - z_j|| / ||x_i - x_j|| on noiseless data (the
    squared ratio is maximized, one square root at the end; differences are formed exactly,
    never by the cancelling |a|^2 + |b|^2 - 2 a.b)."""
    best = 0.0
    for a in range(0, len(x), chunk):
        dx2 = np.square(x[a:a + chunk, None] - x[None]).sum(-1)
        dz2 = np.square(z_clean[a:a + chunk, None] - z_clean[None]).sum(-1)
        ok = dx2 > 1e-24
        if ok.any():
            best = max(best, float((dz2[ok] / dx2[ok]).max()))
    return math.sqrt(best)


def delta_term(D: float, m: int, h2: float, sigma: float, dt: float, alpha: float, eps: float) -> float:
    """Delta(h, sigma, alpha, eps) of Theorem 1 (eq. 23) with s = sigma * sqrt(dt)."""
    s = sigma * math.sqrt(dt)
    c = 1.0 - alpha / 2.0
    return (D**2 * math.sqrt(math.log(4.0 / alpha) / (2.0 * m)) + h2**2 * s**2 / c
            + (D + 2.0 * eps) * h2 * s / math.sqrt(c) + (D + eps) * eps)


def delta_term_corrected(D: float, m: int, h2: float, sigma: float, dt: float, alpha: float,
                         eps: float) -> float:
    """Delta of Theorem 1 with the derivation's slips corrected (module docstring)."""
    s = sigma * math.sqrt(dt)
    c = alpha / 2.0  # Markov at confidence 1 - alpha/2: P(X >= E X / c) <= c
    return (D**2 * math.sqrt(math.log(4.0 / alpha) / (2.0 * m)) + h2**2 * s**2 / c
            + 2.0 * (D + eps) * h2 * s / math.sqrt(c) + (2.0 * D + eps) * eps)


def generalization_bound_corrected(train_mse: float, lip_S: float, lip_T: float, D: float, m: int,
                                   h2: float, sigma: float, dt: float, alpha: float, eps: float) -> float:
    """The right-hand side of Theorem 1 with :func:`delta_term_corrected`."""
    return train_mse + _square(lip_S * lip_T + 1.0) * delta_term_corrected(D, m, h2, sigma, dt, alpha, eps)


def generalization_bound(train_mse: float, lip_S: float, lip_T: float, D: float, m: int,
                         h2: float, sigma: float, dt: float, alpha: float, eps: float) -> float:
    """The right-hand side of Theorem 1."""
    return train_mse + _square(lip_S * lip_T + 1.0) * delta_term(D, m, h2, sigma, dt, alpha, eps)


def _square(v: float) -> float:
    """v**2, inf where it overflows (a certificate of 1e200 gives an infinite bound, not an error)."""
    return v * v


def loss_range(D: float, offset: float, lip: float, Z: float) -> float:
    """An upper bound of the loss ||x - S(z)||^2 wherever ||x|| <= D and ||z|| <= Z, for a network
    S with ||S(0)|| = ``offset`` and Lipschitz constant ``lip``: ||x - S(z)|| <= ||x|| + ||S(0)|| +
    lip ||z|| (the triangle inequality and ||S(z) - S(0)|| <= lip ||z||)."""
    return _square(D + offset + lip * Z)


def heldout_bound(losses: np.ndarray, loss_max: float, alpha: float) -> float:
    """With confidence 1 - alpha, the expected per-trajectory loss is below the mean of the n
    per-trajectory ``losses`` plus ``loss_max`` sqrt(ln(1/alpha) / 2n) (Hoeffding's inequality,
    one-sided), provided the n trajectories are independent draws, independent of the network
    and of ``loss_max``, and every per-trajectory loss lies in [0, loss_max] (truncate them at
    ``loss_max`` first: the bound is then on the expected truncated loss)."""
    losses = np.asarray(losses, float)
    return float(losses.mean() + loss_max * math.sqrt(math.log(1.0 / alpha) / (2.0 * len(losses))))
