"""``lip_exact``: the exact global Lipschitz constant (l2) of a small ReLU network.

A ReLU network f(z) = W_H relu(... relu(W_0 z + b_0) ...) + b_H is continuous and piecewise
linear: its input space splits into linear regions, one per *realizable* activation pattern (a
sign for every hidden neuron that some open set of inputs takes), and on the region of pattern
D = (D_1, ..., D_H) (diagonal 0/1 matrices) its Jacobian is J_D = W_H D_H W_{H-1} ... D_1 W_0.
Along any segment f(b) - f(a) is the integral of J over the regions the segment crosses, so

    ||f||_Lip = max over realizable patterns D of ||J_D||_2,

and the maximum is attained (inside the region). This module finds it by a depth-first search
over the hidden neurons in order (layer 1 first): a node is a partial pattern and the polyhedron
of inputs that take it; a child fixes the next neuron's sign. A child is realizable when its
polyhedron has an interior: a witness point inside it (an input whose pattern is known), or the
largest inscribed ball of radius t > ``tol`` found by a linear program (HiGHS through highspy,
the solver and the package scipy's ``linprog`` uses, called directly for its per-call cost;
:func:`chebyshev_scipy` is the same LP through ``linprog``, which the tests compare; the
Chebyshev centre, rows normalized so that t is a distance in input units). Before the search,
which hyperplanes of a layer cut the region is decided once at the layer's root (the others'
signs are fixed for the whole subtree). The search prunes:

- **witnesses first**: the inputs given (the training data) and random points are sorted into
  the tree at no LP cost; an LP is solved only for a side no witness reaches;
- **bounds**: a node whose every completion has ||J_D|| <= the best value found is not expanded.
  The bound at a node of hidden layer k, with Q = W_{k-1} D_{k-1} ... D_1 W_0 known and the
  neurons A of layer k active, U still open, is
      tail_k * ||Q_{A u U}||_2                          (k < H), or
      ||W_H[:, A] Q_A||_2 + ||W_H[:, U]||_2 ||Q_U||_2   (k = H, the triangle inequality),
  with tail_k >= max over every 0/1 diagonal D of ||W_H D_H ... D_{k+1} W_k||_2 (by enumerating
  the vertices when the layers after k are one of at most 12 neurons, else the product of norms);
  a Frobenius norm (>= the spectral norm) is tried before each singular value decomposition;
- **the last two layers jointly**: on the second-to-last hidden layer with few neurons open, the
  exact maximum over every completion of it and every pattern of the last layer (||J_D|| is
  convex in each diagonal entry, so the vertices bound the box);
- **best first on the last hidden layer**: every completion's ||J_D|| at once, sorted; the first
  realizable one above the best value is the region's maximum.

The value is exact up to the LP's tolerance: a region whose inscribed ball is thinner than
``tol`` (1e-9) is taken as empty. Networks with more than ``max_neurons`` (32) hidden neurons
are not attempted (the result is None, never a guess).

Command line: ``python -m bench.lipschitz`` prints it beside the other certificates.
"""

from __future__ import annotations

import contextlib
import functools
import os
import sys
import time
from collections.abc import Iterator
from dataclasses import dataclass

import numpy as np
from scipy.optimize import linprog

NPWeights = list[tuple[np.ndarray, np.ndarray]]


@dataclass
class ExactResult:
    value: float | None  # None: not computed (too many neurons, or the time limit)
    seconds: float
    regions: int  # realizable complete patterns whose Jacobian was evaluated
    lps: int  # linear programs solved
    pruned: int  # nodes not expanded because of the bound
    status: str  # ok | too large | time limit


def _patterns(n: int) -> np.ndarray:
    """Every 0/1 pattern of n neurons, one row each (``(2^n, n)``, bool; row r is r's bits)."""
    return ((np.arange(2 ** n)[:, None] >> np.arange(n)[None, :]) & 1).astype(bool)


def _vertex_max(W_in: np.ndarray, W_out: np.ndarray) -> float:
    """max over 0/1 diagonals D of ||W_out D W_in||_2 (one hidden layer of at most 12)."""
    d = _patterns(W_in.shape[0]).astype(float)
    return float(_spectral_norms((W_out[None] * d[:, None, :]) @ W_in).max())


def _spectral_norms(M: np.ndarray, above: float = -np.inf) -> np.ndarray:
    """||M_p||_2 of a stack of matrices; entries whose Frobenius norm (>= the spectral norm) is at
    most ``above`` are returned as that Frobenius norm (they cannot exceed ``above`` either way)."""
    fro = np.sqrt(np.einsum("pij,pij->p", M, M))
    out = fro.copy()
    big = fro > above
    if big.any():
        out[big] = np.linalg.svd(M[big], compute_uv=False)[:, 0]
    return out


def _max_norm_at_most(M: np.ndarray, value: float) -> bool:
    """Whether every ||M_p||_2 <= value."""
    return bool(_spectral_norms(M, value).max() <= value)


def _tails(Ws: list[np.ndarray]) -> list[float]:
    """tail[k] (hidden layer k = 1..H, index k-1) >= ||W_H D_H ... D_{k+1} W_k||_2 for every D."""
    H = len(Ws) - 1
    tails = []
    for k in range(1, H + 1):
        if k == H:
            tails.append(float(np.linalg.norm(Ws[H], 2)))
        elif k == H - 1 and Ws[k].shape[0] <= 12:
            tails.append(_vertex_max(Ws[k], Ws[H]))
        else:
            tails.append(float(np.prod([np.linalg.norm(W, 2) for W in Ws[k:]])))
    return tails


def _chebyshev_lp(G: np.ndarray, h: np.ndarray) -> tuple[np.ndarray, np.ndarray, list]:
    """The LP max t s.t. G x + t ||G_i|| <= h, t <= 1 in the variables (x, t): c, A, bounds."""
    n = G.shape[1]
    A = np.hstack([G, np.linalg.norm(G, axis=1)[:, None]])
    c = np.zeros(n + 1)
    c[-1] = -1.0
    return c, A, [(None, None)] * n + [(None, 1.0)]


def chebyshev_scipy(G: np.ndarray, h: np.ndarray) -> tuple[float, np.ndarray | None]:
    """:func:`chebyshev` by ``scipy.optimize.linprog`` (HiGHS): the reference the tests compare."""
    c, A, bounds = _chebyshev_lp(G, h)
    res = linprog(c, A_ub=A, b_ub=h, bounds=bounds, method="highs")
    if res.status != 0:
        return -np.inf, None
    return float(res.x[-1]), res.x[:-1]


@contextlib.contextmanager
def _quiet_stdout() -> Iterator[None]:
    """Silence the process's file descriptor 1 (C++ output bypasses sys.stdout)."""
    sys.stdout.flush()
    saved = os.dup(1)
    try:
        with open(os.devnull, "w") as null:
            os.dup2(null.fileno(), 1)
            yield
    finally:
        os.dup2(saved, 1)
        os.close(saved)


class _HiGHS:
    """One reusable HiGHS instance (highspy, the solver scipy's linprog wraps, called directly:
    linprog's input checks cost several times a tiny LP's solve)."""

    def __init__(self) -> None:
        import highspy

        self.hs = highspy
        with _quiet_stdout():  # HiGHS prints its banner on construction
            self.h = highspy.Highs()
        self.h.setOptionValue("output_flag", False)
        self.h.setOptionValue("log_to_console", False)

    def chebyshev(self, G: np.ndarray, h: np.ndarray) -> tuple[float, np.ndarray | None]:
        hs = self.hs
        c, A, _ = _chebyshev_lp(G, h)
        rows, cols = A.shape
        lp = hs.HighsLp()
        lp.num_col_, lp.num_row_ = cols, rows
        lp.col_cost_ = c
        lp.col_lower_ = np.full(cols, -hs.kHighsInf)
        lp.col_upper_ = np.r_[np.full(cols - 1, hs.kHighsInf), 1.0]
        lp.row_lower_ = np.full(rows, -hs.kHighsInf)
        lp.row_upper_ = np.asarray(h, dtype=float)
        lp.a_matrix_.format_ = hs.MatrixFormat.kRowwise
        lp.a_matrix_.start_ = np.arange(0, rows * cols + 1, cols)
        lp.a_matrix_.index_ = np.tile(np.arange(cols), rows)
        lp.a_matrix_.value_ = A.ravel()
        self.h.clearModel()
        self.h.passModel(lp)
        self.h.run()
        if self.h.getModelStatus() != hs.HighsModelStatus.kOptimal:
            return -np.inf, None
        x = np.array(self.h.getSolution().col_value)
        return float(x[-1]), x[:-1]


def chebyshev(G: np.ndarray, h: np.ndarray) -> tuple[float, np.ndarray | None]:
    """The largest ball inside {x: G x <= h}: its radius t (capped at 1; -inf if the polyhedron
    is empty) and centre. Rows are normalized in the LP, so t is a distance in input units."""
    return _solver().chebyshev(G, h)


@functools.cache
def _solver() -> _HiGHS:
    """The process's one HiGHS instance (made at the first LP)."""
    return _HiGHS()


MAX_ENUMERATED = 16  # the last hidden layer's open neurons enumerated at once (2^16 completions)
JOINT_MAX = 11  # open neurons of the layer before it plus the last layer's, enumerated jointly


class _Timeout(Exception):
    pass


class _Search:
    """The depth-first search of :func:`exact_lipschitz` over one network."""

    def __init__(self, Ws: list[np.ndarray], bs: list[np.ndarray], tol: float, deadline: float,
                 rng: np.random.Generator) -> None:
        self.Ws, self.bs, self.tol, self.deadline, self.rng = Ws, bs, tol, deadline, rng
        self.H = len(Ws) - 1  # hidden layers
        self.n = Ws[0].shape[1]
        self.tails = _tails(Ws)
        self.best = -np.inf  # the largest Jacobian norm of a region found so far
        self.lps = self.regions = self.pruned = 0

    def pre(self, x: np.ndarray) -> list[np.ndarray]:
        """Each hidden layer's pre-activations at the rows of x."""
        out, h = [], x
        for W, b in zip(self.Ws[:-1], self.bs[:-1], strict=True):
            u = h @ W.T + b
            out.append(u)
            h = np.maximum(u, 0.0)
        return out

    def inside(self, pre: list[np.ndarray]) -> np.ndarray:
        """Rows whose every pre-activation is nonzero: the point lies inside a region."""
        ok = np.ones(pre[0].shape[0], dtype=bool)
        for u in pre:
            ok &= np.all(u != 0.0, axis=1)
        return ok

    def seed(self, X: np.ndarray) -> list[np.ndarray]:
        """The witnesses among X (those inside a region; a witness is kept as its layers'
        pre-activations, all the search reads of it), and the best value their own Jacobians
        give."""
        pre = self.pre(X)
        keep = self.inside(pre)
        pre = [u[keep] for u in pre]
        signs = np.concatenate([u > 0 for u in pre], axis=1)
        if not len(signs):
            return pre
        keys = signs @ (1 << np.arange(signs.shape[1], dtype=np.int64))  # one integer per pattern
        _, first = np.unique(keys, return_index=True)
        s = signs[first].astype(float)  # (U, neurons): the distinct patterns, their Jacobians at once
        P, off = np.broadcast_to(np.eye(self.n), (len(s), self.n, self.n)), 0
        for k in range(self.H):
            m = self.Ws[k].shape[0]
            P = s[:, off: off + m, None] * np.einsum("ij,pjk->pik", self.Ws[k], P)
            off += m
        J = np.einsum("ij,pjk->pik", self.Ws[-1], P)
        self.best = max(self.best, float(np.linalg.svd(J, compute_uv=False)[:, 0].max()))
        return pre

    def prunable(self, k: int, Q: np.ndarray, active: np.ndarray, open_: np.ndarray) -> bool:
        """Whether no completion can beat the best value: the Frobenius norm (>= the spectral
        norm) decides most nodes without a singular value decomposition."""
        if not np.isfinite(self.best):
            return False
        if self.bound(k, Q, active, open_, fro=True) <= self.best:
            return True
        return self.bound(k, Q, active, open_) <= self.best

    def joint_prunable(self, k: int, Q: np.ndarray, sign: np.ndarray, open_: np.ndarray) -> bool:
        """On the second-to-last hidden layer with few neurons open: the exact maximum of ||J_D||
        over every 0/1 completion of this layer and every pattern of the last (at most 2^12
        matrices; ||J_D|| is convex in each diagonal entry, so the vertices bound the box)."""
        if k != self.H - 2 or not len(open_) or len(open_) + self.Ws[-2].shape[0] > JOINT_MAX:
            return False
        d = np.broadcast_to(sign > 0, (2 ** len(open_), len(sign))).copy()
        d[:, open_] = _patterns(len(open_))
        A = (self.Ws[k + 1][None] * d[:, None, :]) @ Q  # (2^u, m_last, n): W D Q per completion
        last = _patterns(self.Ws[-2].shape[0]).astype(float)
        WD = self.Ws[-1][None] * last[:, None, :]  # (2^m, out, m_last): W_H D_H per pattern
        M = (WD[None] @ A[:, None]).reshape(-1, self.Ws[-1].shape[0], Q.shape[1])
        return _max_norm_at_most(M, self.best)

    def bound(self, k: int, Q: np.ndarray, active: np.ndarray, open_: np.ndarray, fro: bool = False) -> float:
        """An upper bound of ||J_D|| over every completion (the module docstring's); ``fro``: a
        looser one with Frobenius norms for the matrices' spectral norms."""
        def norm(M: np.ndarray) -> float:
            return float(np.sqrt(np.einsum("ij,ij->", M, M))) if fro else float(np.linalg.norm(M, 2))

        if k < self.H - 1:
            rows = np.concatenate([active, open_])
            return self.tails[k] * norm(Q[rows]) if len(rows) else 0.0
        WH = self.Ws[-1]
        part = norm(WH[:, active] @ Q[active]) if len(active) else 0.0
        if not len(open_):
            return part
        whole = norm(WH[:, open_]) * norm(Q[open_])
        each = float(np.sum(np.linalg.norm(WH[:, open_], axis=0) * np.linalg.norm(Q[open_], axis=1)))
        return part + min(whole, each)

    def witness_lp(self, G: np.ndarray, h: np.ndarray) -> list[np.ndarray] | None:
        """Witnesses inside {G x <= h} with an inscribed ball of radius > tol (its centre and a
        few points of the ball, as pre-activations), or None when the polyhedron is thinner
        than tol."""
        if time.perf_counter() > self.deadline:
            raise _Timeout
        self.lps += 1
        t, x = chebyshev(G, h)
        if x is None or t <= self.tol:
            return None
        u = self.rng.standard_normal((8, self.n))
        u *= (self.rng.random((8, 1)) ** (1 / self.n)) / np.linalg.norm(u, axis=1, keepdims=True)
        X = np.vstack([x, x + 0.9 * t * u])
        pre = self.pre(X)
        keep = self.inside(pre)
        return [p[keep] for p in pre]

    def layer(self, k: int, Q: np.ndarray, c: np.ndarray, G: np.ndarray, h: np.ndarray,
              wp: list[np.ndarray]) -> None:
        """A region complete through hidden layer k - 1; Q x + c is layer k's pre-activation;
        ``wp`` the witnesses inside it."""
        m = Q.shape[0]
        if self.prunable(k, Q, np.zeros(0, int), np.arange(m)):
            self.pruned += 1
            return
        if k == self.H - 1 and m <= MAX_ENUMERATED:  # the bound over every completion, exactly
            if self.completions(Q, np.zeros(m, int), np.arange(m))[1][0] <= self.best:
                self.pruned += 1
                return
        # Which of layer k's hyperplanes cut the region: the others' signs are fixed for the
        # whole subtree (one LP here instead of one at every node below).
        sign = np.zeros(m, dtype=int)  # +1 / -1 fixed, 0 cuts
        scale = 1.0 + float(np.abs(Q).max())
        for i in range(m):
            a = Q[i]
            if np.linalg.norm(a) <= 1e-14 * scale:  # a constant pre-activation
                sign[i] = 1 if c[i] > 0 else -1
                continue
            pos, neg = bool(np.any(wp[k][:, i] > 0)), bool(np.any(wp[k][:, i] < 0))
            for side, seen in ((1, pos), (-1, neg)):
                if seen:
                    continue
                found = self.witness_lp(np.vstack([G, -side * a]), np.concatenate([h, [side * c[i]]]))
                if found is None:
                    sign[i] = -side
                else:
                    wp = [np.vstack([u, v]) for u, v in zip(wp, found)]
        cut = np.flatnonzero(sign == 0)
        if k == self.H - 1 and len(cut) <= MAX_ENUMERATED:
            self.last_layer(Q, c, sign, cut, G, h, wp)
            return
        if k == self.H - 1:  # the largest open contributions first: the bound tightens fastest
            weight = np.linalg.norm(self.Ws[-1][:, cut], axis=0) * np.linalg.norm(Q[cut], axis=1)
            cut = cut[np.argsort(-weight, kind="stable")]
        self.branch(k, Q, c, sign, cut, 0, G, h, wp)

    def completions(self, Q: np.ndarray, sign: np.ndarray, cut: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Every 0/1 completion of the last hidden layer's open neurons ``cut`` (rows of signs,
        +1 / -1) and ||W_H D Q||_2 for each, largest first."""
        bits = _patterns(len(cut))
        d = np.broadcast_to(sign > 0, (len(bits), len(sign))).copy()
        d[:, cut] = bits
        M = (self.Ws[-1][None] * d[:, None, :]) @ Q
        norms = _spectral_norms(M, self.best)  # exact above the best value (the only ones used)
        order = np.argsort(-norms, kind="stable")
        return np.where(bits[order], 1, -1), norms[order]

    def last_layer(self, Q: np.ndarray, c: np.ndarray, sign: np.ndarray, cut: np.ndarray,
                   G: np.ndarray, h: np.ndarray, wp: list[np.ndarray]) -> None:
        """The last hidden layer on a region, best first: its completions sorted by ||J_D||, the
        first realizable one above the best value so far is the region's maximum."""
        signs, norms = self.completions(Q, sign, cut)
        seen = {tuple(r) for r in np.where(wp[-1][:, cut] > 0, 1, -1)}  # witnessed patterns
        for s, value in zip(signs, norms, strict=True):
            if value <= self.best:
                self.pruned += 1
                return
            if tuple(s) not in seen:
                rows = -s[:, None] * Q[cut]  # s_i (q_i x + c_i) >= 0
                if self.witness_lp(np.vstack([G, rows]), np.concatenate([h, s * c[cut]])) is None:
                    continue
            self.regions += 1
            self.best = float(value)
            return

    def branch(self, k: int, Q: np.ndarray, c: np.ndarray, sign: np.ndarray, cut: np.ndarray, idx: int,
               G: np.ndarray, h: np.ndarray, wp: list[np.ndarray]) -> None:
        active = np.flatnonzero(sign > 0)
        if self.prunable(k, Q, active, cut[idx:]) or self.joint_prunable(k, Q, sign, cut[idx:]):
            self.pruned += 1
            return
        if idx == len(cut):  # layer k is complete
            d = (sign > 0).astype(float)
            P, cp = d[:, None] * Q, d * c  # layer k's activations: P x + cp on this region
            if k == self.H - 1:
                self.regions += 1
                self.best = max(self.best, float(np.linalg.norm(self.Ws[-1] @ P, 2)))
                return
            W, b = self.Ws[k + 1], self.bs[k + 1]
            self.layer(k + 1, W @ P, W @ cp + b, G, h, wp)
            return
        i = cut[idx]
        a, ci = Q[i], c[i]
        for side in (1, -1):
            row, rhs = -side * a, side * ci  # side * (a x + c_i) >= 0
            G2, h2 = np.vstack([G, row]), np.concatenate([h, [rhs]])
            sel = side * wp[k][:, i] > 0
            if sel.any():
                wp2 = [u[sel] for u in wp]
            else:
                found = self.witness_lp(G2, h2)
                if found is None:
                    continue
                wp2 = found
            sign2 = sign.copy()
            sign2[i] = side
            self.branch(k, Q, c, sign2, cut, idx + 1, G2, h2, wp2)


def exact_lipschitz(weights: NPWeights, points: np.ndarray | None = None, max_neurons: int = 32,
                    tol: float = 1e-9, n_random: int = 4096, seed: int = 0,
                    time_limit: float = 60.0) -> ExactResult:
    """The exact l2 Lipschitz constant of a plain ReLU network (see the module docstring).
    ``points``: inputs that seed the witnesses (e.g. the training data); ``time_limit`` in
    seconds (past it the result is None with status "time limit")."""
    start = time.perf_counter()
    Ws = [np.asarray(W, dtype=float) for W, _ in weights]
    bs = [np.asarray(b, dtype=float) for _, b in weights]
    n = Ws[0].shape[1]
    if sum(W.shape[0] for W in Ws[:-1]) > max_neurons:
        return ExactResult(None, time.perf_counter() - start, 0, 0, 0, "too large")
    if len(Ws) == 1:  # no hidden layer: a linear map, one region
        return ExactResult(float(np.linalg.norm(Ws[0], 2)), time.perf_counter() - start, 1, 0, 0, "ok")
    rng = np.random.default_rng(seed)
    pts = [rng.standard_normal((n_random, n)) * s for s in (1.0, 10.0, 100.0)]
    if points is not None and len(points):
        p = np.asarray(points, dtype=float)
        pts += [p, p + rng.standard_normal(p.shape) * p.std(axis=0)]
    search = _Search(Ws, bs, tol, start + time_limit, rng)
    wp = search.seed(np.concatenate(pts))
    status = "ok"
    try:
        search.layer(0, Ws[0], bs[0], np.zeros((0, n)), np.zeros(0), wp)
    except _Timeout:
        status = "time limit"
    seconds = time.perf_counter() - start
    value = float(search.best) if status == "ok" and np.isfinite(search.best) else None
    return ExactResult(value, seconds, search.regions, search.lps, search.pruned, status)
