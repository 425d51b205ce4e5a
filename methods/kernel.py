"""``kernel``: the KKL observer whose inverse map is learned by kernel ridge regression (Tang,
*Data-Driven State Observers for Measure-Preserving Systems*, arXiv:2509.20596: the map and its
pseudo-inverse by kernel interpolation / regression in an RKHS), with a certified Lipschitz
constant from the map's RKHS norm.

The map. On filter states standardized by the training samples (zeta = (z - mu) / s),
x_hat(z) = x_bar + sum_i beta_i k(zeta, c_i) over M centers c_i drawn from the training samples
(a Nystrom approximation, so that m = 2000 samples fit in a second): beta minimizes
(1/m) ||X - x_bar - K_mc beta||^2 + lambda tr(beta^T K_cc beta), i.e.
beta = (K_mc^T K_mc + m lambda K_cc)^-1 K_mc^T (X - x_bar) (Rudi, Camoriano & Rosasco 2015,
"Less is more: Nystrom computational regularization"). The kernel's length scale and lambda are
chosen on the validation samples. Kernels: ``gaussian`` (exp(-d^2 / (2 l^2))), ``matern32`` and
``matern52`` (scikit-learn's ``RBF`` and ``Matern``, which compute the kernel matrices).

The certificate. Each component f_j = sum_i beta_ij k(., c_i) lies in the RKHS H of k, with
||f_j||_H^2 = beta_j^T K_cc beta_j. By the reproducing property,
|f_j(a) - f_j(b)| = |<f_j, k_a - k_b>_H| <= ||f_j||_H ||k_a - k_b||_H, and
||k_a - k_b||_H^2 = k(a, a) + k(b, b) - 2 k(a, b) = 2 (1 - kappa(d)) for a kernel kappa of the
distance d = ||a - b||. So ||f(a) - f(b)|| <= (sum_j ||f_j||_H^2)^(1/2) sqrt(2 (1 - kappa(d))), and
for each kernel offered sqrt(2 (1 - kappa(d))) <= c d / l:

- gaussian: 1 - exp(-x) <= x with x = d^2 / (2 l^2): c = 1;
- matern32, kappa = (1 + r) e^-r with r = sqrt3 d / l: g(r) = 1 - (1 + r) e^-r has g' = r e^-r <= r,
  so g <= r^2 / 2 and 2 g <= 3 d^2 / l^2: c = sqrt 3;
- matern52, kappa = (1 + r + r^2 / 3) e^-r with r = sqrt5 d / l: g' = r (1 + r) e^-r / 3 <= r / 3
  ((1 + r) e^-r <= 1), so g <= r^2 / 6 and 2 g <= 5 d^2 / (3 l^2): c = sqrt(5 / 3).

(The Matern kernel of nu = 1/2, kappa = e^-r, gives only sqrt(2 r): a Holder bound, no Lipschitz
constant; it is not offered.) In the filter's own coordinates ||zeta_a - zeta_b|| <=
||z_a - z_b|| / min_k s_k, so the certified constant of z -> x_hat is
L = c (sum_j beta_j^T K_cc beta_j)^(1/2) / (l min_k s_k), an upper bound, checked against the
largest Jacobian norm over sampled points (a lower bound) in tests.
"""

from __future__ import annotations

import math
import time
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, ClassVar, Literal

import numpy as np

from bench.data.datasets import Dataset, stream
from bench.records import at_least, setting
from methods.base import BuildContext, FitReport, MapCertificate, MethodConfig, Observer

KERNELS = ("gaussian", "matern32", "matern52")
# c of the certificate per kernel (the module docstring): ||k_a - k_b||_H <= c ||a - b|| / l.
LIPSCHITZ_FACTOR = {"gaussian": 1.0, "matern32": math.sqrt(3.0), "matern52": math.sqrt(5.0 / 3.0)}
STREAM_CENTERS = 31  # the random stream of the Nystrom centers (bench.data.datasets.stream)


def kernel_matrix(kernel: str, length_scale: float, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """k(a_i, b_j) for rows of ``a (p, d)`` and ``b (q, d)``: scikit-learn's RBF or Matern."""
    from sklearn.gaussian_process.kernels import RBF, Matern

    k = RBF(length_scale) if kernel == "gaussian" else Matern(length_scale, nu=1.5 if kernel == "matern32" else 2.5)
    return k(np.asarray(a, float), np.asarray(b, float))


@dataclass(frozen=True)
class KernelMap:
    """x_hat(z) = x_bar + K((z - mu) / s, C) beta (the module docstring)."""

    kernel: str
    length_scale: float
    ridge: float
    centers: np.ndarray  # (M, n_z), standardized
    beta: np.ndarray  # (M, n)
    x_bar: np.ndarray  # (n,)
    z_shift: np.ndarray  # (n_z,)
    z_scale: np.ndarray  # (n_z,)

    def standardized(self, z: np.ndarray) -> np.ndarray:
        return (np.asarray(z, float) - self.z_shift) / self.z_scale

    def __call__(self, z: np.ndarray) -> np.ndarray:
        """``z (..., n_z) -> x_hat (..., n)``."""
        z = np.asarray(z, float)
        flat = self.standardized(z.reshape(-1, z.shape[-1]))
        out = self.x_bar + kernel_matrix(self.kernel, self.length_scale, flat, self.centers) @ self.beta
        return out.reshape(*z.shape[:-1], self.beta.shape[1])

    def rkhs_norm(self) -> float:
        """(sum_j ||f_j||_H^2)^(1/2) = (tr beta^T K_cc beta)^(1/2)."""
        K = kernel_matrix(self.kernel, self.length_scale, self.centers, self.centers)
        return float(math.sqrt(max(float(np.einsum("ij,ik,kj->", self.beta, K, self.beta)), 0.0)))

    def lipschitz(self) -> float:
        """The certified Lipschitz constant of z -> x_hat (the module docstring's bound)."""
        return LIPSCHITZ_FACTOR[self.kernel] * self.rkhs_norm() / (self.length_scale * float(np.min(self.z_scale)))

    def jacobian_norms(self, z: np.ndarray, h: float = 1e-6) -> np.ndarray:
        """The spectral norm of d x_hat / d z at each row of ``z (p, n_z)`` (central differences):
        their maximum is a lower bound on the Lipschitz constant."""
        z = np.asarray(z, float)
        cols = []
        for i in range(z.shape[1]):
            e = np.zeros(z.shape[1])
            e[i] = h * max(1.0, float(self.z_scale[i]))
            cols.append((self(z + e) - self(z - e)) / (2 * e[i]))
        J = np.stack(cols, axis=-1)  # (p, n, n_z)
        return np.linalg.norm(J, ord=2, axis=(1, 2))

    def arrays(self) -> dict[str, np.ndarray]:
        return {"centers": self.centers, "beta": self.beta, "x_bar": self.x_bar, "z_shift": self.z_shift,
                "z_scale": self.z_scale, "length_scale": np.array(self.length_scale), "ridge": np.array(self.ridge)}


def ridge_coefficients(K_mc: np.ndarray, K_cc: np.ndarray, y: np.ndarray, ridge: float) -> np.ndarray:
    """Nystrom kernel ridge regression's beta = (K_mc^T K_mc + m lambda K_cc)^-1 K_mc^T y, for
    targets ``y (m, n)`` already centred."""
    from scipy.linalg import solve

    lhs = K_mc.T @ K_mc + len(K_mc) * ridge * K_cc
    lhs += 1e-10 * np.trace(lhs) / len(lhs) * np.eye(len(lhs))  # (a jitter: K_cc may be near singular)
    return solve(lhs, K_mc.T @ y, assume_a="pos")


def select_kernel_map(z: np.ndarray, x: np.ndarray, z_val: np.ndarray, x_val: np.ndarray, kernel: str,
                      n_centers: int, seed: int, length_scales: Sequence[float], ridges: Sequence[float]
                      ) -> tuple[KernelMap, float, float]:
    """The map of lowest validation MSE over ``length_scales`` (multiples of the median distance
    between standardized centers) and ``ridges`` (the kernel matrices made once per length
    scale); returns it, its training and its validation MSE."""
    z, x = np.asarray(z, float), np.asarray(x, float)
    z_shift = z.mean(axis=0)
    z_scale = z.std(axis=0)
    z_scale = np.where(z_scale > 0, z_scale, 1.0)
    rng = stream(seed, STREAM_CENTERS)
    pick = rng.choice(len(z), size=min(n_centers, len(z)), replace=False)
    centers = (z[np.sort(pick)] - z_shift) / z_scale
    d = np.sqrt(np.sum((centers[:, None] - centers[None]) ** 2, axis=-1))
    median = float(np.median(d[np.triu_indices(len(centers), 1)])) if len(centers) > 1 else 1.0
    zeta, zeta_val = (z - z_shift) / z_scale, (np.asarray(z_val, float) - z_shift) / z_scale
    x_bar = x.mean(axis=0)
    best: tuple[float, KernelMap] | None = None
    for factor in length_scales:
        ell = factor * median
        K_mc, K_cc = kernel_matrix(kernel, ell, zeta, centers), kernel_matrix(kernel, ell, centers, centers)
        K_vc = kernel_matrix(kernel, ell, zeta_val, centers)
        for ridge in ridges:
            beta = ridge_coefficients(K_mc, K_cc, x - x_bar, ridge)
            val = float(np.mean(np.sum((x_bar + K_vc @ beta - x_val) ** 2, axis=-1)))
            if np.isfinite(val) and (best is None or val < best[0]):
                best = (val, KernelMap(kernel, float(ell), float(ridge), centers, beta, x_bar, z_shift, z_scale))
    assert best is not None
    val, fitted = best
    train = float(np.mean(np.sum((fitted(z) - x) ** 2, axis=-1)))
    return fitted, train, val


@dataclass(frozen=True, kw_only=True)
class KernelConfig(MethodConfig):
    """``method=kernel``: T_dagger by Nystrom kernel ridge regression (the module docstring)."""

    name: ClassVar[str] = "kernel"
    kernel: Literal["gaussian", "matern32", "matern52"] = setting(
        "gaussian", doc="the kernel: gaussian, matern32 or matern52 (each with its certified Lipschitz constant)")
    n_centers: int = at_least(1, 500, "Nystrom centers, drawn from the training samples")
    length_scales: list[float] = setting([0.1, 0.3, 1.0, 3.0], gt=0.0,
                                         doc="length scales tried, in multiples of the centers' median distance")
    ridges: list[float] = setting([1e-8, 1e-6, 1e-4, 1e-2], gt=0.0, doc="ridge parameters lambda tried")

    def build(self, ctx: BuildContext) -> KernelObserver:
        return KernelObserver(ctx.system, ctx.kkl, ctx.seed, self)


class KernelObserver(Observer):
    name = "kernel"

    def __init__(self, system: Any, kkl: Any, seed: int, cfg: KernelConfig) -> None:
        super().__init__(system, kkl, seed)
        self.cfg = cfg
        self.map: KernelMap | None = None

    def fit(self, data: Dataset) -> FitReport:
        start = time.perf_counter()
        self.map, train, val = select_kernel_map(data.z_train, data.x_train, data.z_val, data.x_val, self.cfg.kernel,
                                                 self.cfg.n_centers, self.seed, self.cfg.length_scales, self.cfg.ridges)
        return FitReport(train_mse=train, val_mse=val, n_params=int(self.map.beta.size),
                         fit_seconds=time.perf_counter() - start)

    def estimate(self, t: np.ndarray, y: np.ndarray, u: np.ndarray | None = None) -> np.ndarray:
        if self.map is None:
            raise RuntimeError("kernel: estimate() before fit()")
        return self.map(self.kkl.filter(y, t=t, u=u))

    def map_certificate(self, data: Dataset) -> MapCertificate:
        """The RKHS-norm constant (``lip_rkhs``), checked against the largest Jacobian norm at
        the training samples."""
        assert self.map is not None
        upper = self.map.lipschitz()
        lower = float(self.map.jacobian_norms(data.z_train).max())
        if not lower <= upper * (1 + 1e-9):
            raise ArithmeticError(f"kernel: the certified constant {upper:.6g} is below a sampled Jacobian norm "
                                  f"{lower:.6g}")
        offset = float(np.linalg.norm(self.map(np.zeros(data.z_train.shape[-1]))))
        return MapCertificate("lip_rkhs", upper, lower, offset)

    def save(self, run_dir: Path) -> None:
        assert self.map is not None
        np.savez(run_dir / "kernel.npz", **self.map.arrays())

    def load(self, run_dir: Path) -> None:
        with np.load(run_dir / "kernel.npz", allow_pickle=False) as f:
            a = {k: np.asarray(f[k], dtype=float) for k in f.files}
        self.map = KernelMap(self.cfg.kernel, float(a["length_scale"]), float(a["ridge"]), a["centers"], a["beta"],
                             a["x_bar"], a["z_shift"], a["z_scale"])
