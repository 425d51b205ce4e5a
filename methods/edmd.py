"""``edmd``: the EDMD observer (after Ye & Tang, *EDMD-Based Robust Observer Synthesis for
Nonlinear Systems*, arXiv:2509.09812): a linear model of a dictionary of the state, identified
from data by extended dynamic mode decomposition, a bound on its error, and an observer gain
synthesized by linear matrix inequalities (cvxpy).

The lifted model. The dictionary psi(x) (default: the states and their monomials of degree 2 ..
``method.degree``, no constant; the states come first, so x = the first n entries of psi) along
the training trajectories, its time derivative by central differences, and the continuous-time
generator fitted by least squares on the training side of the validation split:
d psi / dt ~ A psi + B u (B: the inputs, where the system has any). The output is one of the
dictionary's coordinates (y = C psi, C selecting the measured states; a system whose output is
not a state coordinate is refused).

The error bound. The model's residual r = d psi / dt - A psi - B u is bounded incrementally on the
training samples: ||r_i - r_j|| <= delta ||psi_i - psi_j||, delta the largest ratio over
``method.pairs`` random pairs (a sampled estimate, as the networks' lower bounds; the paper bounds
the residual by the lifted state itself, with a deterministic part from the finite dictionary
and a probabilistic one from the samples: this is the suite's incremental, sampled variant).

The gain, for the observer d psi_hat / dt = A psi_hat + B u + L (y - C psi_hat), whose error
e = psi - psi_hat obeys de/dt = (A - L C) e + (r(psi) - r(psi_hat)):

- ``method.synthesis=l2`` (the default): the smallest L2 gain from the model error to the
  estimation error, [[A^T P + P A - C^T Y^T - Y C + I, P], [P, -g I]] <= 0, minimizing g (gain
  sqrt g); it has a solution whenever (A, C) is detectable;
- ``method.synthesis=decay``: find P > 0 and Y (L = P^-1 Y) with
  [[A^T P + P A - C^T Y^T - Y C + 2 alpha P + delta^2 I, P], [P, -I]] <= 0 (the S-procedure over the
  sector): V = e^T P e then decays at least at rate 2 alpha, so ||e|| at rate alpha
  (``method.rate``); it needs delta small beside what the gain can absorb, which the sampled
  delta of the suite's nonlinear systems is not (the default is l2 for that reason).

An infeasible LMI is a failed run whose error names the solver's status. The observer is
integrated exactly between samples (zero-order hold of y and u, matrix exponentials), from
psi(x_mean).
"""

from __future__ import annotations

import itertools
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any, ClassVar, Literal

import numpy as np

from bench.data.datasets import Dataset, Trajectories, stream
from bench.records import ConfigError, at_least, nonneg, setting
from methods.base import BuildContext, FitReport, MethodConfig, Observer
from systems.base import System

STREAM_PAIRS = 33  # the random stream of the sector bound's sampled pairs


def exponents(n: int, degree: int) -> np.ndarray:
    """The dictionary's monomials as exponent rows: the n states first, then degree 2 .. degree."""
    rows = [tuple(int(i == j) for j in range(n)) for i in range(n)]
    for d in range(2, degree + 1):
        for combo in itertools.combinations_with_replacement(range(n), d):
            rows.append(tuple(combo.count(j) for j in range(n)))
    return np.array(rows, dtype=int)


def lift(x: np.ndarray, powers: np.ndarray) -> np.ndarray:
    """psi(x): ``(..., n) -> (..., N)``."""
    return np.prod(np.asarray(x, float)[..., None, :] ** powers, axis=-1)


@dataclass(frozen=True)
class LiftedModel:
    """d psi / dt = A psi + B u, y = C psi, with its incremental error bound delta."""

    powers: np.ndarray
    A: np.ndarray
    B: np.ndarray  # (N, m); (N, 0) without inputs
    C: np.ndarray
    delta: float


def fit_lifted(trajectories: Trajectories, powers: np.ndarray, C: np.ndarray, pairs: int, seed: int) -> LiftedModel:
    """EDMD's generator on the training side of ``trajectories`` (the module docstring)."""
    psis, dpsis, us = [], [], []
    for j, (t, x, held) in enumerate(zip(trajectories.t, trajectories.x, trajectories.held)):
        psi = lift(x, powers)
        dpsi = np.gradient(psi, t, axis=0)
        keep = ~held
        keep[[0, -1]] = False  # one-sided differences at the ends
        psis.append(psi[keep])
        dpsis.append(dpsi[keep])
        us.append(np.zeros((keep.sum(), 0)) if trajectories.u is None else np.asarray(trajectories.u[j])[keep])
    Psi, dPsi, U = np.concatenate(psis), np.concatenate(dpsis), np.concatenate(us)
    regressors = np.hstack([Psi, U])
    coef = np.linalg.lstsq(regressors, dPsi, rcond=None)[0].T  # (N, N + m)
    A, B = coef[:, :Psi.shape[1]], coef[:, Psi.shape[1]:]
    residual = dPsi - Psi @ A.T - U @ B.T
    rng = stream(seed, STREAM_PAIRS)
    i, k = rng.integers(len(Psi), size=pairs), rng.integers(len(Psi), size=pairs)
    apart = np.linalg.norm(Psi[i] - Psi[k], axis=1)
    ok = apart > 1e-12
    delta = float(np.max(np.linalg.norm(residual[i] - residual[k], axis=1)[ok] / apart[ok])) if ok.any() else 0.0
    return LiftedModel(powers, A, B, C, delta)


class SynthesisError(ArithmeticError):
    """An LMI without a solution (the solver's status in the message)."""


def synthesize(A: np.ndarray, C: np.ndarray, delta: float, synthesis: str, rate: float) -> tuple[np.ndarray, float]:
    """The observer gain L (N, p) by the module docstring's LMIs, and the certified figure: the
    decay rate alpha (``decay``) or the L2 gain (``l2``)."""
    import cvxpy as cp

    N, p = A.shape[0], C.shape[0]
    P = cp.Variable((N, N), symmetric=True)
    Y = cp.Variable((N, p))
    lyap = A.T @ P + P @ A - C.T @ Y.T - Y @ C
    eye = np.eye(N)
    margin = 1e-6
    if synthesis == "decay":
        block = cp.bmat([[lyap + 2 * rate * P + delta ** 2 * eye, P], [P, -eye]])
        constraints = [P >> margin * eye, 0.5 * (block + block.T) << -margin * np.eye(2 * N)]
        problem = cp.Problem(cp.Minimize(cp.trace(P)), constraints)
    else:
        g = cp.Variable()
        block = cp.bmat([[lyap + eye, P], [P, -g * eye]])
        constraints = [P >> margin * eye, 0.5 * (block + block.T) << -margin * np.eye(2 * N)]
        problem = cp.Problem(cp.Minimize(g), constraints)
    try:
        problem.solve(solver="CLARABEL")
    except cp.SolverError as exc:
        raise SynthesisError(f"edmd: the {synthesis} LMI failed in the solver ({exc})") from None
    if problem.status not in ("optimal", "optimal_inaccurate") or P.value is None:
        raise SynthesisError(f"edmd: the {synthesis} LMI is {problem.status} (delta = {delta:.3g}"
                             + (f", rate = {rate:g})" if synthesis == "decay" else ")"))
    Pv = 0.5 * (P.value + P.value.T)
    L = np.linalg.solve(Pv, Y.value)
    return L, (rate if synthesis == "decay" else float(np.sqrt(max(g.value, 0.0))))


def discrete(F: np.ndarray, G: np.ndarray, h: float) -> tuple[np.ndarray, np.ndarray]:
    """Exact zero-order-hold discretization of dz/dt = F z + G v over a step h."""
    from scipy.linalg import expm

    N, q = F.shape[0], G.shape[1]
    M = np.zeros((N + q, N + q))
    M[:N, :N], M[:N, N:] = F * h, G * h
    E = expm(M)
    return E[:N, :N], E[:N, N:]


RATE = 0.1  # method.rate's default


def output_rows(system: System) -> np.ndarray:
    """The output map's rows ``(p, n)``, dh/dx at the origin (the system's public Jacobian): for an
    output that reads state coordinates, the selection matrix C of y = C x."""
    return np.reshape(system.h_jacobian(np.zeros(system.n)), (system.n_y, system.n))


@dataclass(frozen=True, kw_only=True)
class EDMDConfig(MethodConfig):
    """``method=edmd``: the EDMD observer (the module docstring)."""

    name: ClassVar[str] = "edmd"
    degree: int = at_least(1, 2, "the dictionary's highest monomial degree (1: the states alone)")
    synthesis: Literal["decay", "l2"] = setting("l2", doc="the gain's LMI: the smallest L2 gain from model error to "
                                                 "estimation error, or a decay rate (method.rate)")
    rate: float = nonneg(RATE, "synthesis=decay: the certified decay rate alpha of the estimation error")
    pairs: int = at_least(10, 20000, "sampled pairs of the sector bound's estimate")

    @property
    def learns_from_trajectories(self) -> bool:
        return True  # a model identified from every state of the training trajectories

    def check_system(self, system: System, key: str) -> None:
        if self.synthesis == "l2" and self.rate != RATE:
            raise ConfigError(f"{key}.rate: applies to {key}.synthesis=decay (the l2 synthesis has no rate); "
                              f"add {key}.synthesis=decay")
        rows = output_rows(system)
        probes = np.linspace(-3.0, 2.0, 4 * system.n).reshape(4, system.n)  # y = C x away from the origin too
        linear = np.allclose(np.reshape(system.h(probes), (4, -1)), probes @ rows.T)
        if not linear or not np.all(np.isin(rows, (0.0, 1.0))) or not np.all(rows.sum(axis=1) == 1):
            raise ConfigError(f"{key}: edmd reads the output as a state coordinate; {system.name}'s output is not one")

    def build(self, ctx: BuildContext) -> EDMDObserver:
        return EDMDObserver(ctx.system, ctx.kkl, ctx.seed, self)


class EDMDObserver(Observer):
    name = "edmd"

    def __init__(self, system: System, kkl: Any, seed: int, cfg: EDMDConfig) -> None:
        super().__init__(system, kkl, seed)
        self.cfg = cfg
        self.model: LiftedModel | None = None
        self.L: np.ndarray | None = None
        self.psi0: np.ndarray | None = None
        self.certified = float("nan")

    def output_matrix(self, N: int) -> np.ndarray:
        rows = output_rows(self.system)
        C = np.zeros((rows.shape[0], N))
        C[:, :self.system.n] = rows
        return C

    def fit(self, data: Dataset) -> FitReport:
        start = time.perf_counter()
        if data.trajectories is None:
            raise ValueError("edmd: the data set has no training trajectories")
        powers = exponents(self.system.n, self.cfg.degree)
        self.model = fit_lifted(data.trajectories, powers, self.output_matrix(len(powers)), self.cfg.pairs, self.seed)
        self.L, self.certified = synthesize(self.model.A, self.model.C, self.model.delta, self.cfg.synthesis,
                                            self.cfg.rate)
        self.psi0 = lift(np.asarray(data.x_mean, float), powers)
        return FitReport(n_params=int(self.model.A.size + self.model.B.size + self.L.size),
                         fit_seconds=time.perf_counter() - start)

    def estimate(self, t: np.ndarray, y: np.ndarray, u: np.ndarray | None = None) -> np.ndarray:
        if self.model is None or self.L is None or self.psi0 is None:
            raise RuntimeError("edmd: estimate() before fit()")
        m = self.model
        y = np.asarray(y, float)
        y = y[None] if y.ndim == (1 if self.system.n_y == 1 else 2) else y
        Y = y.reshape(y.shape[0], y.shape[1], -1)
        B, T = Y.shape[:2]
        U = np.zeros((B, T, 0)) if u is None or m.B.shape[1] == 0 else np.asarray(u, float).reshape(B, T, -1)
        F, G = m.A - self.L @ m.C, np.hstack([self.L, m.B])
        V = np.concatenate([Y, U], axis=-1)
        t = np.asarray(t, float)
        steps = np.broadcast_to(np.diff(t, axis=-1), (B, T - 1)) if T > 1 else np.zeros((B, 0))
        cache: dict[float, tuple[np.ndarray, np.ndarray]] = {}
        psi = np.repeat(self.psi0[None], B, axis=0)
        out = np.empty((B, T, self.system.n))
        out[:, 0] = psi[:, :self.system.n]
        for k in range(T - 1):
            hs = np.round(steps[:, k], 12)
            nxt = np.empty_like(psi)
            for h in np.unique(hs):
                if float(h) not in cache:
                    cache[float(h)] = discrete(F, G, float(h))
                Phi, Gam = cache[float(h)]
                rows = hs == h
                nxt[rows] = psi[rows] @ Phi.T + V[rows, k] @ Gam.T
            psi = nxt
            out[:, k + 1] = psi[:, :self.system.n]
        return out

    def save(self, run_dir: Path) -> None:
        m = self.model
        assert m is not None and self.L is not None and self.psi0 is not None
        np.savez(run_dir / "edmd.npz", powers=m.powers, A=m.A, B=m.B, C=m.C, delta=np.array(m.delta), L=self.L,
                 psi0=self.psi0, certified=np.array(self.certified))

    def load(self, run_dir: Path) -> None:
        with np.load(run_dir / "edmd.npz", allow_pickle=False) as f:
            a = {k: np.asarray(f[k]) for k in f.files}
        self.model = LiftedModel(a["powers"].astype(int), a["A"].astype(float), a["B"].astype(float),
                                 a["C"].astype(float), float(a["delta"]))
        self.L, self.psi0 = a["L"].astype(float), a["psi0"].astype(float)
        self.certified = float(a["certified"])
