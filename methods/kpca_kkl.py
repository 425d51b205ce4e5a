"""``kpca_kkl``: learning without the state. The KKL filter's states of every training instant
are mapped to n coordinates by kernel PCA, with no state label (Tang, *Data-driven state
observation for nonlinear systems based on online learning*: a KKL observer followed by kernel
dimensionality reduction, whose estimates are diffeomorphic to the states); a calibration map
from those coordinates to x is then fitted on the few labelled instants (``data.labels``).

The coordinates. On filter states standardized by the training instants' mean and spread, an RBF
kernel PCA (scikit-learn's ``KernelPCA``) fitted on at most ``method.n_fit`` of the training
instants (drawn from the seed's own stream; every instant, labelled or not, is a candidate), with
length scale ``l`` a multiple of the fitted points' median distance (gamma = 1 / (2 l^2)). The
number of coordinates: n, the state's dimension, or 2n (a map diffeomorphic onto its image needs
up to 2n coordinates, Whitney).

The calibration, fitted on the labelled instants only: ``affine`` (least squares, x = W c + b)
or ``ridge`` (kernel ridge regression on the coordinates, RBF at the coordinates' median
distance, scikit-learn's ``KernelRidge``). Length scale, number of coordinates, calibration and
its ridge are chosen on the validation samples.

What it assumes: the filter states of the training instants cover the attractor (as for every
KKL method), and enough labels to fix a map of n (or 2n) coordinates: an affine calibration
needs at least n + 1 labels, one per coordinate and the offset.
"""

from __future__ import annotations

import dataclasses
import functools
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any, ClassVar, Literal

import numpy as np

from bench.data.datasets import Dataset, stream
from bench.records import at_least, setting
from methods.base import BuildContext, FitReport, MethodConfig, Observer

KINDS = ("affine", "ridge")  # the calibrations, saved by their index (archives hold numbers only)
STREAM_FIT = 32  # the random stream of the kernel PCA's fitted points (bench.data.datasets.stream)


def rbf(a: np.ndarray, b: np.ndarray, gamma: float) -> np.ndarray:
    """exp(-gamma ||a_i - b_j||^2)."""
    from sklearn.metrics.pairwise import rbf_kernel

    return rbf_kernel(np.asarray(a, float), np.asarray(b, float), gamma=gamma)


def _median_distance(a: np.ndarray) -> float:
    d = np.sqrt(np.sum((a[:, None] - a[None]) ** 2, axis=-1))
    upper = d[np.triu_indices(len(a), 1)]
    return float(np.median(upper)) if len(upper) else 1.0


@dataclass(frozen=True)
class Coordinates:
    """Kernel PCA's map z -> c from the arrays it keeps (``X_fit_``, ``eigenvectors_``,
    ``eigenvalues_``): c = K_centred(zeta, X_fit) alpha / sqrt(lambda), as ``KernelPCA.transform``."""

    fit: np.ndarray  # (p, n_z) standardized fitted points
    vectors: np.ndarray  # (p, k)
    values: np.ndarray  # (k,)
    gamma: float
    z_shift: np.ndarray
    z_scale: np.ndarray

    @functools.cached_property
    def _fit_means(self) -> tuple[np.ndarray, float]:
        K_fit = rbf(self.fit, self.fit, self.gamma)
        return K_fit.mean(axis=0), float(K_fit.mean())

    def __call__(self, z: np.ndarray) -> np.ndarray:
        z = np.asarray(z, float)
        flat = (z.reshape(-1, z.shape[-1]) - self.z_shift) / self.z_scale
        cols, total = self._fit_means
        K = rbf(flat, self.fit, self.gamma)
        K = K - K.mean(axis=1, keepdims=True) - cols[None] + total
        keep = self.values > 0
        c = np.zeros((len(flat), len(self.values)))
        c[:, keep] = K @ (self.vectors[:, keep] / np.sqrt(self.values[keep]))
        return c.reshape(*z.shape[:-1], len(self.values))


def fit_coordinates(z: np.ndarray, n_components: int, scale: float, n_fit: int, seed: int) -> Coordinates:
    """Kernel PCA of the filter states ``z`` (every training instant) to ``n_components``."""
    from sklearn.decomposition import KernelPCA

    z = np.asarray(z, float)
    shift, spread = z.mean(axis=0), z.std(axis=0)
    spread = np.where(spread > 0, spread, 1.0)
    pick = np.sort(stream(seed, STREAM_FIT).choice(len(z), size=min(n_fit, len(z)), replace=False))
    fit = (z[pick] - shift) / spread
    ell = scale * _median_distance(fit)
    gamma = 1.0 / (2.0 * ell * ell)
    kpca = KernelPCA(n_components=n_components, kernel="rbf", gamma=gamma, eigen_solver="arpack",
                     random_state=int(seed)).fit(fit)  # the leading eigenvectors only (ARPACK, seeded)
    return Coordinates(fit, np.asarray(kpca.eigenvectors_, float), np.asarray(kpca.eigenvalues_, float), gamma,
                       shift, spread)


def leading(coords: Coordinates, k: int) -> Coordinates:
    """The first ``k`` coordinates (the eigenvectors come sorted by eigenvalue)."""
    return dataclasses.replace(coords, vectors=coords.vectors[:, :k], values=coords.values[:k])


@dataclass(frozen=True)
class Calibration:
    """c -> x: affine (``weights (k + 1, n)``) or kernel ridge (``weights`` the dual coefficients
    over ``centers``)."""

    kind: str
    weights: np.ndarray
    centers: np.ndarray
    gamma: float

    def __call__(self, c: np.ndarray) -> np.ndarray:
        c = np.asarray(c, float)
        flat = c.reshape(-1, c.shape[-1])
        if self.kind == "affine":
            out = np.hstack([flat, np.ones((len(flat), 1))]) @ self.weights
        else:
            out = rbf(flat, self.centers, self.gamma) @ self.weights[:-1] + self.weights[-1]
        return out.reshape(*c.shape[:-1], self.weights.shape[1])


def fit_calibration(c: np.ndarray, x: np.ndarray, kind: str, ridge: float) -> Calibration:
    """The calibration map on the labelled instants' coordinates ``c`` and states ``x``."""
    c, x = np.asarray(c, float), np.asarray(x, float)
    if kind == "affine":
        W = np.linalg.lstsq(np.hstack([c, np.ones((len(c), 1))]), x, rcond=None)[0]
        return Calibration("affine", W, np.zeros((0, c.shape[1])), 0.0)
    from sklearn.kernel_ridge import KernelRidge

    ell = _median_distance(c)
    gamma = 1.0 / (2.0 * ell * ell) if ell > 0 else 1.0
    mean = x.mean(axis=0)
    fitted = KernelRidge(alpha=ridge, kernel="rbf", gamma=gamma).fit(c, x - mean)
    return Calibration("ridge", np.vstack([np.asarray(fitted.dual_coef_, float).reshape(len(c), -1), mean]), c, gamma)


@dataclass(frozen=True, kw_only=True)
class KpcaKKLConfig(MethodConfig):
    """``method=kpca_kkl``: kernel PCA of the KKL states, calibrated on the labels (the module
    docstring)."""

    name: ClassVar[str] = "kpca_kkl"
    n_fit: int = at_least(10, 1000, "training instants the kernel PCA is fitted on")
    scales: list[float] = setting([0.5, 1.0, 2.0], gt=0.0, doc="kernel PCA length scales tried, in multiples "
                                  "of the fitted points' median distance")
    components: list[Literal["n", "2n"]] = setting(["n", "2n"], doc="numbers of coordinates tried")
    calibrations: list[Literal["affine", "ridge"]] = setting(["affine", "ridge"], doc="calibration maps tried")
    ridges: list[float] = setting([1e-6, 1e-3, 1e-1], gt=0.0, doc="ridge calibration's regularization tried")

    def build(self, ctx: BuildContext) -> KpcaKKLObserver:
        return KpcaKKLObserver(ctx.system, ctx.kkl, ctx.seed, self)


class KpcaKKLObserver(Observer):
    name = "kpca_kkl"

    def __init__(self, system: Any, kkl: Any, seed: int, cfg: KpcaKKLConfig) -> None:
        super().__init__(system, kkl, seed)
        self.cfg = cfg
        self.coordinates: Coordinates | None = None
        self.calibration: Calibration | None = None

    def fit(self, data: Dataset) -> FitReport:
        start = time.perf_counter()
        z_all = data.z_train if data.z_train_all is None else data.z_train_all
        n = self.system.n
        best: tuple[float, Coordinates, Calibration] | None = None
        counts = sorted({n if comp == "n" else 2 * n for comp in self.cfg.components})
        for scale in self.cfg.scales:
            widest = fit_coordinates(z_all, counts[-1], scale, self.cfg.n_fit, self.seed)
            for k in counts:
                coords = leading(widest, k)
                c_train, c_val = coords(data.z_train), coords(data.z_val)
                for kind in dict.fromkeys(self.cfg.calibrations):
                    for ridge in (self.cfg.ridges if kind == "ridge" else [0.0]):
                        cal = fit_calibration(c_train, data.x_train, kind, ridge)
                        val = float(np.mean(np.sum((cal(c_val) - data.x_val) ** 2, axis=-1)))
                        if np.isfinite(val) and (best is None or val < best[0]):
                            best = (val, coords, cal)
        if best is None:
            raise FloatingPointError("kpca_kkl: no setting gives a finite validation loss")
        val, self.coordinates, self.calibration = best
        train = float(np.mean(np.sum((self._map(data.z_train) - data.x_train) ** 2, axis=-1)))
        return FitReport(train_mse=train, val_mse=val, n_params=int(self.calibration.weights.size),
                         fit_seconds=time.perf_counter() - start)

    def _map(self, z: np.ndarray) -> np.ndarray:
        assert self.coordinates is not None and self.calibration is not None
        return self.calibration(self.coordinates(z))

    def estimate(self, t: np.ndarray, y: np.ndarray, u: np.ndarray | None = None) -> np.ndarray:
        if self.coordinates is None:
            raise RuntimeError("kpca_kkl: estimate() before fit()")
        return self._map(self.kkl.filter(y, t=t, u=u))

    def save(self, run_dir: Path) -> None:
        c, cal = self.coordinates, self.calibration
        assert c is not None and cal is not None
        np.savez(run_dir / "kpca.npz", fit=c.fit, vectors=c.vectors, values=c.values, gamma=np.array(c.gamma),
                 z_shift=c.z_shift, z_scale=c.z_scale, kind=np.array(KINDS.index(cal.kind)), weights=cal.weights,
                 centers=cal.centers, cal_gamma=np.array(cal.gamma))

    def load(self, run_dir: Path) -> None:
        with np.load(run_dir / "kpca.npz", allow_pickle=False) as f:
            a = {k: f[k] for k in f.files}
        index = int(a["kind"])
        if index not in range(len(KINDS)):
            raise ValueError(f"{run_dir}/kpca.npz: unknown calibration {index}")
        kind = KINDS[index]
        self.coordinates = Coordinates(*(np.asarray(a[k], float) for k in ("fit", "vectors", "values")),
                                       float(a["gamma"]), np.asarray(a["z_shift"], float),
                                       np.asarray(a["z_scale"], float))
        self.calibration = Calibration(kind, np.asarray(a["weights"], float), np.asarray(a["centers"], float),
                                       float(a["cal_gamma"]))
