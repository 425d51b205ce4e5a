"""Lipschitz certificates of a plain ReLU network (read from ``weights.npz``).

- ``lip_pon``: the product of spectral norms prod_l ||W_l||_2 (paper eq. 4), always valid.
- Every bound is computed on :func:`rebalance`'s copy of the network (the same function, each
  hidden neuron's incoming and outgoing weights balanced by powers of two).
- ``lip_sdp``: LipSDP-Neuron (Fazlyab et al., NeurIPS 2019, Thm. 2 with slopes in [0, 1] and
  diagonal multipliers T_l = diag(lambda_l) >= 0 per hidden layer). The LMI, in the stacked
  variables (x_0, x_1, ..., x_L) (input, then each hidden layer's activations), is

      M(rho, T) = [[-rho I,  W_0^T T_1,                               ]
                   [T_1 W_0, -2 T_1,    W_1^T T_2,                    ]
                   [         T_2 W_1,   -2 T_2,  ...                  ]
                   [                    ...,     -2 T_L + W_L^T W_L   ]]  <= 0

  and then ||f||_Lip <= sqrt(rho). The solver's rho is never reported: from its multipliers
  the smallest rho that makes M <= 0 is recomputed in float64 by the Schur complement,
  rho(T) = lambda_max(C^T (-H)^-1 C) = ||L^-1 C||_2^2 with -H = L L^T (Cholesky of the hidden
  block H, C the first block column), then M(rho_c, T) at a slightly larger rho_c is checked
  negative definite by its eigenvalues, with a margin for their round-off. Multipliers that fail
  are repaired (lambda + delta max(lambda)); if the solver fails (or the network is large), an
  interior-point method built for this LMI runs from the product-of-norms multipliers; a
  network's own structural multipliers (a WM network's T_l = gamma Psi_l^2) are verified the same
  way; ``lip_pon`` is the last resort. The smallest proven value is reported.
- ``lip_exact``: the exact constant of a network of at most ``lipschitz.exact_max_neurons``
  hidden neurons, by enumerating its linear regions (:mod:`bench.certificates.exact`); None where it
  is off, too large or past its time limit (never a guess).
- ``lip_lower``: an empirical lower bound, the largest Jacobian spectral norm over the given
  points and a multi-start gradient ascent on the difference quotient (any pair is a valid lower
  bound).

The LMI is built from matrix blocks once per architecture (cvxpy Parameters, so a second network
of the same shape reuses the compiled problem). Weights are first scaled to unit spectral norm
per layer (ReLU is positively homogeneous, so the bound scales back by prod ||W_l||).

Command line: ``python -m bench.lipschitz PATH/weights.npz`` (or a run directory).
"""

from __future__ import annotations

import time
import warnings
from dataclasses import dataclass

import numpy as np

from bench.certificates.config import LipschitzConfig
from bench.certificates.exact import exact_lipschitz

NPWeights = list[tuple[np.ndarray, np.ndarray]]
EPS = np.finfo(np.float64).eps
MARGINS = (1e-9, 1e-7, 1e-5)


@dataclass
class Certificate:
    lip_pon: float
    lip_sdp: float
    lip_lower: float | None
    sdp_method: str  # sdp | sdp+repair | barrier | structure | pon
    solver_status: str
    seconds: float
    lip_exact: float | None = None
    exact_seconds: float | None = None
    exact_status: str = "off"  # off | ok | too large | time limit | inconsistent
    # What proves lip_sdp, for checking it again (a cached certificate): rho_c and the
    # multipliers of the rebalanced, normalized network (:func:`verify_certificate`).
    proof: dict | None = None


def spectral_norms(weights: NPWeights) -> list[float]:
    return [float(np.linalg.norm(W, 2)) for W, _ in weights]


def product_of_norms(weights: NPWeights) -> float:
    return float(np.prod(spectral_norms(weights)))


def _normalized(weights: NPWeights) -> tuple[list[np.ndarray], float]:
    norms = spectral_norms(weights)
    if min(norms) == 0.0:
        return [W for W, _ in weights], 0.0
    return [W / s for (W, _), s in zip(weights, norms)], float(np.prod(norms))


def _log2_norms(W: np.ndarray, axis: int) -> np.ndarray:
    """log2 of the Euclidean norms of W's rows (axis=1) or columns (axis=0), without over- or
    underflow (each scaled by its largest entry first); -inf for a zero vector."""
    top = np.abs(W).max(axis=axis)
    safe = np.where(top > 0, top, 1.0)
    scaled = W / (safe[:, None] if axis == 1 else safe[None, :])
    with np.errstate(divide="ignore"):
        return np.where(top > 0, np.log2(safe) + np.log2(np.linalg.norm(scaled, axis=axis)), -np.inf)


def prune_dead(weights: NPWeights) -> tuple[NPWeights, list[np.ndarray]]:
    """The same function's Lipschitz structure without the hidden neurons that cannot move the
    output: an outgoing column of zeros (e.g. a WM neuron with psi = e^-500, whose column
    underflowed to 0 while its incoming row overflowed) or an incoming row of zeros (a constant
    activation). Removing them changes no increment f(a) - f(b), so every Lipschitz constant is
    the same; returns the weights and, per hidden layer, the indices of the neurons kept."""
    Ws = [np.asarray(W, dtype=float) for W, _ in weights]
    bs = [np.asarray(b, dtype=float) for _, b in weights]
    kept = [np.arange(W.shape[0]) for W in Ws[:-1]]
    changed = True
    while changed:
        changed = False
        for layer in range(len(Ws) - 1):
            live = np.any(Ws[layer + 1] != 0, axis=0) & np.any(Ws[layer] != 0, axis=1)
            if not live.all() and live.any():
                Ws[layer], bs[layer] = Ws[layer][live], bs[layer][live]
                Ws[layer + 1] = Ws[layer + 1][:, live]
                kept[layer] = kept[layer][live]
                changed = True
    return list(zip(Ws, bs)), kept


def rebalance(weights: NPWeights, sweeps: int = 8) -> tuple[NPWeights, list[np.ndarray]]:
    """The same network with every hidden neuron rescaled so that its incoming row and outgoing
    column have about equal norms: neuron j of hidden layer l scaled by t_j > 0 (its row of W_l
    and its bias times t_j, its column of W_{l+1} over t_j) leaves a ReLU network's function
    unchanged. The t_j are powers of two, so the rescaled weights are the same function exactly
    (no rounding). Returns the weights and each hidden layer's t (a LipSDP multiplier T_j of the
    original network is T_j / t_j^2 for the rescaled one). Without it, a network whose layers are
    scaled by a WM network's Psi = e^s with s ~ 20 makes the LMI too ill-conditioned to verify."""
    Ws = [np.array(W, dtype=float) for W, _ in weights]
    bs = [np.array(b, dtype=float) for _, b in weights]
    ts = [np.ones(W.shape[0]) for W in Ws[:-1]]
    for _ in range(sweeps):
        changed = False
        for layer in range(len(Ws) - 1):
            r = _log2_norms(Ws[layer], axis=1)
            c = _log2_norms(Ws[layer + 1], axis=0)
            ok = np.isfinite(r) & np.isfinite(c)
            t = np.ones_like(r)
            # in logarithms: for neurons scaled by e^+-500 the norms, or c / r, over- or underflow
            t[ok] = np.exp2(np.round(0.5 * (c[ok] - r[ok])))
            if np.any(t != 1.0):
                changed = True
                Ws[layer] *= t[:, None]
                bs[layer] *= t
                Ws[layer + 1] /= t[None, :]
                ts[layer] *= t
        if not changed:
            break
    return list(zip(Ws, bs)), ts


def _lmi_structure(Ws: list[np.ndarray]) -> tuple[int, int, np.ndarray, np.ndarray]:
    """n0, N, the vectors g_k (columns, n x N) with dM/dlambda_k = e_k g_k^T + g_k e_k^T, and the
    constant F = blkdiag(0, ..., W_L^T W_L), so that M = -rho E0 E0^T + sum_k lambda_k (e_k g_k^T
    + g_k e_k^T) + F."""
    n0 = Ws[0].shape[1]
    widths = [W.shape[0] for W in Ws[:-1]]
    N = sum(widths)
    n = n0 + N
    starts = np.cumsum([n0, *widths])  # where each hidden layer starts in the stacked vector
    prev = np.concatenate([[0], starts[:-1]])
    G = np.zeros((n, N))
    k = 0
    for layer, W in enumerate(Ws[:-1]):
        a = prev[layer]
        for r in range(W.shape[0]):
            G[a:a + W.shape[1], k] = W[r]
            G[n0 + k, k] = -1.0
            k += 1
    F = np.zeros((n, n))
    F[starts[-2]:, starts[-2]:] = Ws[-1].T @ Ws[-1]
    return n0, N, G, F


def lmi_matrix(Ws: list[np.ndarray], lams: list[np.ndarray], rho: float) -> np.ndarray:
    """M(rho, T) of the LipSDP-Neuron LMI (float64), from :func:`_lmi_structure`."""
    n0, _, G, F = _lmi_structure(Ws)
    GL = G * np.concatenate(lams)
    M = F.copy()
    M[:n0, :n0] -= rho * np.eye(n0)
    M[n0:, :] += GL.T
    M[:, n0:] += GL
    return M


def lmi_blocks(Ws: list[np.ndarray], lams: list[np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
    """The hidden block H and the first block column C of M (float64)."""
    n0 = Ws[0].shape[1]
    M = lmi_matrix(Ws, lams, 0.0)
    return M[n0:, n0:], M[n0:, :n0]


def exact_rho(Ws: list[np.ndarray], lams: list[np.ndarray]) -> float | None:
    """The smallest rho with M(rho, T) <= 0 for these multipliers, or None if -H is not PD."""
    if any(np.any(lam < 0) for lam in lams):
        return None
    H, C = lmi_blocks(Ws, lams)
    try:
        L = np.linalg.cholesky(-H)
    except np.linalg.LinAlgError:
        return None
    from scipy.linalg import solve_triangular

    X = solve_triangular(L, C, lower=True)
    return float(np.linalg.norm(X, 2) ** 2)


def verified_sqrt_rho(Ws: list[np.ndarray], lams: list[np.ndarray]) -> float | None:
    """sqrt(rho_c) for a rho_c at which M(rho_c, T) is proven negative definite, or None."""
    rho_c = verified_rho(Ws, lams)
    return None if rho_c is None else float(np.sqrt(rho_c))


def verified_rho(Ws: list[np.ndarray], lams: list[np.ndarray]) -> float | None:
    """A rho_c at which M(rho_c, T) is proven negative definite (:func:`lmi_holds`), or None."""
    rho = exact_rho(Ws, lams)
    if rho is None or not np.isfinite(rho):
        return None
    for margin in MARGINS:
        rho_c = rho * (1.0 + margin) + 1e-300
        if lmi_holds(Ws, lams, rho_c):
            return rho_c
    return None


def lmi_holds(Ws: list[np.ndarray], lams: list[np.ndarray], rho_c: float) -> bool:
    """Whether M(rho_c, T) is negative definite, proven in float64: eigvalsh is backward stable
    (computed eigenvalues within ~ n eps ||M|| of the true), so the largest must be below minus
    that slack; multipliers must be non-negative (T_l >= 0 is part of the theorem)."""
    if not all(np.all(lam >= 0) and np.all(np.isfinite(lam)) for lam in lams):
        return False
    M = lmi_matrix(Ws, lams, rho_c)
    eig = np.linalg.eigvalsh(M)
    slack = 10.0 * M.shape[0] * EPS * np.abs(eig).max()
    return bool(eig.max() < -slack)


def product_multipliers(Ws: list[np.ndarray]) -> list[np.ndarray]:
    """Multipliers T_l = t_l I that certify prod ||W_l|| (t_L = ||W_L||^2, t_l = t_{l+1}||W_l||^2),
    slightly inflated layer by layer so that -H is strictly positive definite."""
    norms = [np.linalg.norm(W, 2) for W in Ws]
    L = len(Ws) - 1
    t = [0.0] * (L + 1)
    t[L] = norms[L] ** 2 * 1.01
    for layer in range(L - 1, 0, -1):
        t[layer] = t[layer + 1] * norms[layer] ** 2 * 1.01
    return [np.full(Ws[layer - 1].shape[0], t[layer]) for layer in range(1, L + 1)]


_PROBLEMS: dict[tuple[int, ...], tuple] = {}


def _sdp_problem(shapes: tuple[tuple[int, int], ...]):
    """The LipSDP-Neuron problem for an architecture, compiled once (cvxpy Parameters)."""
    import cvxpy as cp

    key = tuple(s for shape in shapes for s in shape)
    if key in _PROBLEMS:
        return _PROBLEMS[key]
    n0 = shapes[0][1]
    widths = [s[0] for s in shapes[:-1]]
    Wp = [cp.Parameter(shape) for shape in shapes[:-1]]
    G = cp.Parameter((widths[-1], widths[-1]), PSD=True)  # W_L^T W_L
    lams = [cp.Variable(w, nonneg=True) for w in widths]
    rho = cp.Variable(nonneg=True)
    n_blocks = len(widths) + 1
    sizes = [n0, *widths]
    blocks = [[None] * n_blocks for _ in range(n_blocks)]
    for i in range(n_blocks):
        for j in range(n_blocks):
            blocks[i][j] = np.zeros((sizes[i], sizes[j]))
    blocks[0][0] = -rho * np.eye(n0)
    for layer, lam in enumerate(lams):
        i = layer + 1
        TW = cp.diag(lam) @ Wp[layer]
        blocks[i][i - 1] = TW
        blocks[i - 1][i] = TW.T
        blocks[i][i] = -2 * cp.diag(lam) + (G if layer == len(lams) - 1 else 0)
    M = cp.bmat(blocks)
    prob = cp.Problem(cp.Minimize(rho), [-(M + M.T) / 2 >> 0])
    _PROBLEMS[key] = (prob, Wp, G, lams)
    return _PROBLEMS[key]


def solve_lipsdp(Ws: list[np.ndarray], solver: str = "CVXOPT") -> tuple[list[np.ndarray] | None, str]:
    """Multipliers from the SDP (normalized weights), and the solver's status."""
    import cvxpy as cp

    prob, Wp, G, lams = _sdp_problem(tuple(W.shape for W in Ws))
    for p, W in zip(Wp, Ws[:-1]):
        p.value = W
    G.value = Ws[-1].T @ Ws[-1]
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            prob.solve(solver=solver)
    except (cp.error.SolverError, ValueError, ArithmeticError) as exc:
        return None, f"error:{type(exc).__name__}"
    if prob.status not in ("optimal", "optimal_inaccurate") or any(lam.value is None for lam in lams):
        return None, str(prob.status)
    return [np.maximum(np.asarray(lam.value, dtype=float), 0.0) for lam in lams], str(prob.status)


def barrier_multipliers(Ws: list[np.ndarray], lams0: list[np.ndarray], rel_tol: float = 1e-7,
                        mu: float = 10.0, max_newton: int = 60) -> list[np.ndarray]:
    """LipSDP-Neuron by a primal log-barrier interior-point method built for this LMI (Boyd &
    Vandenberghe, Sec. 11.3): minimize t rho - log det(-M) - sum log lambda by Newton's method
    for t = t0, mu t0, ... until the duality-gap bound m / t < rel_tol * rho. The Hessian of
    -log det S (S = -M) is tr(S^-1 S_i S^-1 S_j); with the rank-2 derivatives above it is
    2 (Z o Z^T + X o Y) with X = E^T P E, Y = G^T P G, Z = E^T P G, P = S^-1: O(n^3) per step,
    where a generic SDP solver pays O(N n^3). Starts from the (strictly feasible) product-of-norms
    multipliers ``lams0``."""
    from scipy.linalg import cho_factor, cho_solve

    n0, N, G, _ = _lmi_structure(Ws)
    n = n0 + N
    idx = np.arange(n0, n)
    widths = [W.shape[0] for W in Ws[:-1]]
    off = np.cumsum([0, *widths])

    def split(lam: np.ndarray) -> list[np.ndarray]:
        return [lam[off[i]:off[i + 1]] for i in range(len(widths))]

    def S_of(rho: float, lam: np.ndarray) -> np.ndarray:
        return -lmi_matrix(Ws, split(lam), rho)

    def phi(t: float, rho: float, lam: np.ndarray) -> float | None:
        if np.any(lam <= 0):
            return None
        try:
            c = cho_factor(S_of(rho, lam), lower=True)
        except np.linalg.LinAlgError:
            return None
        return t * rho - 2 * np.sum(np.log(np.diag(c[0]))) - np.sum(np.log(lam))

    lam = np.concatenate(lams0).astype(float)
    rho0 = exact_rho(Ws, lams0)
    rho = 1.1 * (rho0 if rho0 is not None else 1.0) + 1e-9
    m = n + N
    t = m / rho
    while True:
        for _ in range(max_newton):
            P = cho_solve(cho_factor(S_of(rho, lam), lower=True), np.eye(n))
            PG = P @ G
            Z, X, Y = PG[idx], P[np.ix_(idx, idx)], G.T @ PG
            PE0 = P[:, :n0]
            grad = np.concatenate([[t - np.trace(PE0[:n0])], 2 * np.diag(Z) - 1.0 / lam])
            H = np.empty((N + 1, N + 1))
            H[0, 0] = np.sum(PE0[:n0] ** 2)
            H[0, 1:] = H[1:, 0] = -2 * np.sum((G.T @ PE0) * PE0[idx], axis=1)
            H[1:, 1:] = 2 * (Z * Z.T + X * Y) + np.diag(1.0 / lam**2)
            step = -np.linalg.solve(H, grad)
            dec2 = float(-grad @ step)
            if dec2 / 2 < 1e-9:
                break
            phi0 = phi(t, rho, lam)
            s = 1.0
            while s > 1e-12:  # backtracking, staying strictly feasible
                val = phi(t, rho + s * step[0], lam + s * step[1:])
                if val is not None and phi0 is not None and val <= phi0 - 0.25 * s * dec2:
                    break
                s *= 0.5
            rho, lam = rho + s * step[0], lam + s * step[1:]
        if m / t < rel_tol * rho:
            break
        t *= mu
    return split(lam)


def lipsdp_upper_bound(weights: NPWeights, solver: str = "CVXOPT", max_cvxpy_neurons: int = 32,
                       log_multipliers: list[np.ndarray] | None = None) -> tuple[float, str, str]:
    """(the smallest proven upper bound, how it was proven, the solver's status): see
    :func:`upper_bound_and_proof`."""
    return upper_bound_and_proof(weights, solver, max_cvxpy_neurons, log_multipliers)[:3]


def _prepared(weights: NPWeights) -> tuple[NPWeights, list[np.ndarray], list[np.ndarray], float, list[np.ndarray]]:
    """The network every bound is computed on: dead neurons pruned, rebalanced, normalized;
    (pruned and rebalanced weights, the kept neurons, the normalized W_l, prod ||W_l||, the
    rebalancing factors)."""
    weights, kept = prune_dead(weights)
    weights, ts = rebalance(weights)
    Ws, scale = _normalized(weights)
    return weights, kept, Ws, scale, ts


def upper_bound_and_proof(weights: NPWeights, solver: str = "CVXOPT", max_cvxpy_neurons: int = 32,
                          log_multipliers: list[np.ndarray] | None = None
                          ) -> tuple[float, str, str, dict | None]:
    """(the smallest proven upper bound, how it was proven, the solver's status, its proof).

    Networks with at most ``max_cvxpy_neurons`` hidden neurons go to cvxpy (``solver``, CVXOPT by
    default); larger ones, and any whose solver fails, to :func:`barrier_multipliers`.
    ``log_multipliers``, the logarithms of multipliers for the weights as given (a WM network's
    structural ones), are verified as one more candidate (``structure``) on the rebalanced and
    normalized network: rescaling neuron j by t_j divides its T_j by t_j^2, and dividing every
    W_i by sigma_i = ||W_i|| divides hidden layer l's T_l by prod_{i > l} sigma_i^2 (and rho by
    prod_i sigma_i^2), all in logarithms until the end, so that e^(2s) never overflows."""
    pon = product_of_norms(weights)
    if len(weights) == 1:
        return pon, "exact-linear", "n/a", None
    # pruned (the same increments, no neuron that cannot act), rebalanced (the same function,
    # better conditioned) and normalized
    weights, kept, Ws, scale, ts = _prepared(weights)
    if log_multipliers is not None:
        log_multipliers = [np.asarray(lm, float)[k] for lm, k in zip(log_multipliers, kept, strict=True)]
    pon = min(pon, product_of_norms(weights))
    if scale == 0.0:
        return 0.0, "zero-layer", "n/a", None
    candidates: list[tuple[float, str, list | None]] = [(1.0, "pon", None)]  # normalized: prod ||W|| = 1
    if log_multipliers is not None:
        log_sigma = np.log(spectral_norms(weights))
        lams = [np.exp(np.asarray(lm, float) - 2.0 * np.log(t) - 2.0 * log_sigma[i + 1:].sum())
                for i, (lm, t) in enumerate(zip(log_multipliers, ts, strict=True))]
        value = verified_rho(Ws, lams) if all(np.all(np.isfinite(lam)) for lam in lams) else None
        if value is not None:
            candidates.append((value, "structure", lams))
    n_hidden = sum(W.shape[0] for W in Ws[:-1])
    lams, status = (solve_lipsdp(Ws, solver) if n_hidden <= max_cvxpy_neurons
                    else (None, "skipped:large"))
    proven = None
    if lams is not None:
        proven = verified_rho(Ws, lams)
        if proven is not None:
            candidates.append((proven, "sdp", lams))
        else:
            for delta in (1e-9, 1e-6, 1e-3):
                top = max(float(lam.max()) for lam in lams) or 1.0
                repaired = [lam + delta * top for lam in lams]
                value = verified_rho(Ws, repaired)
                if value is not None:
                    candidates.append((value, "sdp+repair", repaired))
                    proven = value
                    break
    if proven is None:
        try:
            barrier = barrier_multipliers(Ws, product_multipliers(Ws))
            value = verified_rho(Ws, barrier)
        except (np.linalg.LinAlgError, ValueError, FloatingPointError):
            value = None
        if value is not None:
            candidates.append((value, "barrier", barrier))
    rho_c, how, proof_lams = min(candidates, key=lambda c: c[0])  # (rho_c for the normalized net; 1 for pon)
    if how == "pon":
        return pon, how, status, None
    proof = {"rho_c": float(rho_c), "lams": [np.asarray(lam, float).tolist() for lam in proof_lams]}
    return sqrt_rho_bound(rho_c, scale), how, status, proof


def sqrt_rho_bound(rho_c: float, scale: float) -> float:
    """The reported bound of a proven rho_c on the normalized network: sqrt(rho_c) times prod
    ||W_l||, with a relative 4 eps for the product's round-off."""
    return float(float(np.sqrt(rho_c)) * scale * (1 + 4 * EPS))


def verify_certificate(weights: NPWeights, cert: Certificate) -> bool:
    """Whether ``cert`` (read back from a cache) holds for ``weights``: lip_pon is their product
    of spectral norms; lip_sdp is proven again, as a fresh certificate is, from its stored
    multipliers (M(rho_c, T) negative definite on the same rebalanced, normalized network) or is
    the product of norms (or exact for a linear map); lip_lower <= lip_sdp and lip_exact lies in
    [lip_lower, lip_sdp]."""
    try:
        pon = product_of_norms(weights)
        if not np.isclose(cert.lip_pon, pon, rtol=1e-12, atol=0):
            return False
        up = float(cert.lip_sdp)
        if not np.isfinite(up) or up < 0:
            return False
        if cert.sdp_method in ("pon", "exact-linear"):
            pruned, _, _, _, _ = _prepared(weights) if len(weights) > 1 else (weights, 0, 0, 0, 0)
            if up < min(pon, product_of_norms(pruned)) * (1 - 1e-12):
                return False
        elif cert.sdp_method == "zero-layer":
            if _prepared(weights)[3] != 0.0 or up != 0.0:
                return False
        else:
            proof = cert.proof or {}
            _, _, Ws, scale, _ = _prepared(weights)
            lams = [np.asarray(lam, float) for lam in proof["lams"]]
            rho_c = float(proof["rho_c"])
            if [lam.shape[0] for lam in lams] != [W.shape[0] for W in Ws[:-1]]:
                return False
            if not (lmi_holds(Ws, lams, rho_c) and up >= sqrt_rho_bound(rho_c, scale)):
                return False
        low = cert.lip_lower
        if low is not None and not (0 <= low <= up * (1 + 1e-9)):
            return False
        exact = cert.lip_exact
        if exact is not None and not ((low or 0.0) <= exact * (1 + 1e-9) and exact <= up * (1 + 1e-9)):
            return False
    except (KeyError, TypeError, ValueError, np.linalg.LinAlgError):
        return False
    return True





def jacobian_norms(weights: NPWeights, z: np.ndarray) -> np.ndarray:
    """||df/dz||_2 at each row of z (the activation pattern at z; exact off the kinks)."""
    h = np.asarray(z, dtype=float)
    J = np.broadcast_to(np.eye(h.shape[1]), (h.shape[0], h.shape[1], h.shape[1]))
    for i, (W, b) in enumerate(weights):
        pre = h @ W.T + b
        J = np.einsum("oi,pij->poj", W, J)
        if i < len(weights) - 1:
            active = pre > 0
            J = J * active[:, :, None]
            h = np.maximum(pre, 0.0)
    return np.linalg.norm(J, 2, axis=(1, 2))


def lower_bound(weights: NPWeights, points: np.ndarray, starts: int = 16, steps: int = 100,
                seed: int = 0) -> float:
    """max(Jacobian norms over ``points``, difference quotients after gradient ascent)."""
    return lower_bounds([weights], [points], [seed], starts, steps)[0]


def lower_bounds(nets: list[NPWeights], points: list[np.ndarray], seeds: list[int], starts: int = 16,
                 steps: int = 100) -> list[float]:
    """:func:`lower_bound` of several networks of one architecture, their ascents run as one
    stack: each network keeps its own points, seed, starting pairs and step size, and Adam (written
    out here, torch's update with a step size per network) acts element-wise, so a network's
    value does not depend on the others in the stack (to round-off)."""
    import torch

    from bench.training.relu_net import numpy_forward, relu_forward

    if len({tuple(W.shape for W, _ in net) for net in nets}) > 1:
        raise ValueError("lower_bounds: the networks must share one architecture")
    best, z0, d0, lrs = [], [], [], []
    for weights, pts, seed in zip(nets, points, seeds, strict=True):
        pts = np.asarray(pts, dtype=float)
        jn = jacobian_norms(weights, pts)
        best.append(float(jn.max()))
        rng = np.random.default_rng(seed)
        order = np.argsort(jn)[::-1]
        chosen = np.concatenate([order[: starts // 2], rng.choice(len(pts), starts - starts // 2)])
        scale = pts.std(axis=0).mean() + 1e-12
        z0.append(pts[chosen])
        d0.append(rng.standard_normal(z0[-1].shape) * 1e-2 * scale)
        lrs.append(1e-2 * scale)
    f64 = torch.float64
    Wt = [(torch.as_tensor(np.stack([net[i][0] for net in nets])),
           torch.as_tensor(np.stack([net[i][1] for net in nets]))) for i in range(len(nets[0]))]
    params = [torch.tensor(np.stack(z0), dtype=f64, requires_grad=True),
              torch.tensor(np.stack(d0), dtype=f64, requires_grad=True)]
    lr = torch.tensor(lrs, dtype=f64).view(-1, 1, 1)
    moments = [(torch.zeros_like(p), torch.zeros_like(p)) for p in params]
    beta1, beta2, eps = 0.9, 0.999, 1e-8  # torch.optim.Adam's defaults
    for step in range(1, steps + 1):
        z1, d = params
        ratio = (relu_forward(z1 + d, Wt) - relu_forward(z1, Wt)).norm(dim=-1) / d.norm(dim=-1).clamp_min(1e-300)
        grads = torch.autograd.grad(-ratio.sum(), params)
        with torch.no_grad():
            for p, g, (m, v) in zip(params, grads, moments, strict=True):
                m.mul_(beta1).add_(g, alpha=1 - beta1)
                v.mul_(beta2).addcmul_(g, g, value=1 - beta2)
                denom = (v / (1 - beta2**step)).sqrt_().add_(eps)
                p.sub_(lr / (1 - beta1**step) * m / denom)
    out = []
    for k, weights in enumerate(nets):
        a = params[0][k].detach().numpy()
        b = a + params[1][k].detach().numpy()
        num = np.linalg.norm(numpy_forward(b, weights) - numpy_forward(a, weights), axis=1)
        den = np.linalg.norm(b - a, axis=1)
        ok = den > 0
        value = best[k]
        if ok.any():
            value = max(value, float((num[ok] / den[ok]).max()))
        out.append(max(value, float(jacobian_norms(weights, np.concatenate([a, b])).max())))
    return out


def certify(weights: NPWeights, points: np.ndarray | None = None, seed: int = 0,
            solver: str = "CVXOPT", log_multipliers: list[np.ndarray] | None = None,
            config: LipschitzConfig | None = None) -> Certificate:
    """All the constants of one network; ``points`` (inputs) for the lower bound and the exact
    constant's witnesses; ``log_multipliers``: the logarithms of a candidate for LipSDP's
    multipliers (see :func:`lipsdp_upper_bound`); ``config``: the ``lipschitz.*`` keys (default:
    their defaults)."""
    return certify_many([weights], [points], [seed], solver, [log_multipliers], config)[0]


def certify_many(nets: list[NPWeights], points: list[np.ndarray | None], seeds: list[int],
                 solver: str = "CVXOPT", log_multipliers: list[list[np.ndarray] | None] | None = None,
                 config: LipschitzConfig | None = None) -> list[Certificate]:
    """:func:`certify` of several networks: the SDPs one by one, the lower bounds' ascents as one
    stack per architecture (:func:`lower_bounds`), the exact constants one by one. A
    certificate's ``seconds`` is its upper bound's time (the SDP and its verification), as for
    one network; ``exact_seconds`` the exact constant's."""
    config = config or LipschitzConfig()
    from threadpoolctl import threadpool_limits

    log_multipliers = log_multipliers or [None] * len(nets)
    uppers, seconds = [], []
    for weights, mult in zip(nets, log_multipliers, strict=True):
        start = time.perf_counter()
        with threadpool_limits(1):  # small dense matrices: BLAS threads only contend
            uppers.append(upper_bound_and_proof(weights, solver, log_multipliers=mult))
        seconds.append(time.perf_counter() - start)
    pts = [np.random.default_rng(seed).standard_normal((512, net[0][0].shape[1])) if p is None else p
           for net, p, seed in zip(nets, points, seeds, strict=True)]
    lowers: list[float] = [0.0] * len(nets)
    groups: dict[tuple, list[int]] = {}
    for i, net in enumerate(nets):
        groups.setdefault(tuple(W.shape for W, _ in net), []).append(i)
    for idx in groups.values():
        values = lower_bounds([nets[i] for i in idx], [pts[i] for i in idx], [seeds[i] for i in idx])
        for i, v in zip(idx, values, strict=True):
            lowers[i] = v
    certs = []
    for net, p, seed, up, low, sec in zip(nets, points, seeds, uppers, lowers, seconds, strict=True):
        cert = Certificate(product_of_norms(net), up[0], low, up[1], up[2], sec, proof=up[3])
        if config.exact:
            res = exact_lipschitz(net, p, max_neurons=config.exact_max_neurons,
                                  time_limit=config.exact_time_limit, seed=seed)
            cert.lip_exact, cert.exact_seconds, cert.exact_status = res.value, res.seconds, res.status
            if res.value is not None and not (low <= res.value * (1 + 1e-9) and res.value <= up[0] * (1 + 1e-9)):
                # Outside the proven bracket: a failure of the search, never reported as exact.
                cert.lip_exact, cert.exact_status = None, "inconsistent"
        certs.append(cert)
    return certs
