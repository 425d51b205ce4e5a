"""Wang–Manchester Lipschitz-bounded networks (paper Definitions 1 and 2), stacked.

Free ("direct") parameters per sandwich layer l (input width c, output width d):
``X (K, d, d), Y (K, c, d), s (K, d), b (K, d)``; the output half-sandwich layer has
``X (K, n, n), Y (K, c, n), b (K, n)``. :meth:`WangManchesterStack.explicit` maps them to the
weights of the equivalent plain ReLU network; training differentiates through it at every step
(nothing is cached across optimizer steps), by a hand-written adjoint that tests check against
autograd through the same forward (:func:`direct_to_explicit`).
"""

from __future__ import annotations

import functools
import math
from collections.abc import Callable

import numpy as np
import torch
from torch import nn

from bench.training.compiled import compiled
from bench.training.relu_net import Weights, mse_and_grads
from bench.training.train import StackModel, zero_failed

SQRT2 = math.sqrt(2.0)


def cayley(X: torch.Tensor, Y: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """The Cayley transform of eq. (5): ``M = [(I+Z)^-1 (I-Z)]^T``, ``N = [-2 Y (I+Z)^-1]^T``,
    with ``Z = X - X^T + Y^T Y``. Batched over the leading axis; solves, never inverses.

    Shapes: ``X (K, d, d)``, ``Y (K, c, d)`` -> ``M (K, d, d)``, ``N (K, d, c)``.
    """
    P, Q = _cayley_solve(X, Y)
    return 2.0 * P - _eye(X), -2.0 * Q


@functools.lru_cache(maxsize=64)
def _identity(K: int, d: int, dtype: torch.dtype) -> torch.Tensor:
    """``I_d`` broadcast to ``(K, d, d)`` (a view, never written to), made once per shape."""
    return torch.eye(d, dtype=dtype).expand(K, d, d)


def _eye(X: torch.Tensor) -> torch.Tensor:
    if torch.compiler.is_compiling():  # (a traced function makes its constants itself)
        return torch.eye(X.shape[-1], dtype=X.dtype).expand(X.shape[0], X.shape[-1], X.shape[-1])
    return _identity(X.shape[0], X.shape[-1], X.dtype)


def _cayley_solve(X: torch.Tensor, Y: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """``P = (I + Z^T)^-1`` and ``Q = P Y^T``, from one solve with the right-hand sides
    ``[I, Y^T]`` side by side. Then (I+Z)^-1 and (I-Z) commute and (I+Z)^-1 (I-Z) = 2 (I+Z)^-1 - I,
    so :func:`cayley`'s ``M = 2P - I`` and ``N = -2Q``.
    """
    d = X.shape[-1]
    eye = _eye(X)
    Yt = Y.transpose(-1, -2)
    A = torch.baddbmm(X.transpose(-1, -2) - X, Yt, Y) + eye  # I + Z^T
    sol = torch.linalg.solve_ex(A, torch.cat([eye, Yt], dim=-1))[0]  # A is never singular
    return sol[..., :d], sol[..., d:]


class WangManchesterStack(StackModel):
    """K Wang–Manchester networks ``z -> x`` with Lipschitz bound ``gamma[k]`` each.

    h^0 = sqrt(gamma) z; h^{l+1} = Xi(h^l) (sandwich, eq. 5); x = sqrt(gamma) N^nu h^nu + b^nu.
    """

    def __init__(self, n_in: int, hidden: list[int], n_out: int, gamma: torch.Tensor) -> None:
        super().__init__()
        K = gamma.shape[0]
        self.widths = [n_in, *hidden, n_out]
        self.register_buffer("gamma", gamma.to(torch.float64))
        self.X = nn.ParameterList()
        self.Y = nn.ParameterList()
        self.s = nn.ParameterList()
        self.b = nn.ParameterList()
        for c, d in zip(self.widths[:-1], self.widths[1:], strict=False):
            f64 = torch.float64
            self.X.append(nn.Parameter(torch.zeros(K, d, d, dtype=f64)))
            self.Y.append(nn.Parameter(torch.zeros(K, c, d, dtype=f64)))
            self.b.append(nn.Parameter(torch.zeros(K, d, dtype=f64)))
        for d in hidden:
            self.s.append(nn.Parameter(torch.zeros(K, d, dtype=torch.float64)))

    @property
    def K(self) -> int:
        return self.gamma.shape[0]

    def init_member(self, k: int, gen: torch.Generator, out_bias: torch.Tensor, output_scale: float = 1.0) -> None:
        """Initialize network k: [X; Y] Glorot-normal (as RobustNeuralNetworks.jl), s = 0
        (Psi = I), hidden biases U(-1/sqrt(c), 1/sqrt(c)), output bias = ``out_bias``; the
        output layer's Y times ``output_scale`` (``method.init=unit_gain``)."""
        with torch.no_grad():
            for i, (c, d) in enumerate(zip(self.widths[:-1], self.widths[1:], strict=False)):
                std = math.sqrt(2.0 / (c + 2 * d))
                self.X[i][k] = std * torch.randn(d, d, generator=gen, dtype=torch.float64)
                self.Y[i][k] = std * torch.randn(c, d, generator=gen, dtype=torch.float64)
                if i == len(self.widths) - 2:
                    self.Y[i][k] *= output_scale
                if i < len(self.widths) - 2:
                    bound = 1.0 / math.sqrt(c)
                    u = torch.rand(d, generator=gen, dtype=torch.float64)
                    self.b[i][k] = (2 * u - 1) * bound
                    self.s[i][k] = 0.0
                else:
                    self.b[i][k] = out_bias

    def explicit(self) -> Weights:
        """The plain ReLU weights of all K networks; differentiable (by the hand-written adjoint
        of :class:`_DirectToExplicit`, checked against autograd in tests/test_wm.py)."""
        L = len(self.widths) - 1
        Ws = _DirectToExplicit.apply(self.gamma.sqrt(), L, *self.X, *self.Y, *self.s)
        return list(zip(Ws, self.b, strict=True))

    def explicit_autograd(self) -> Weights:
        """The plain weights by plain torch operations (autograd, the reference)."""
        return direct_to_explicit(self)

    def loss_and_grads(self, z: torch.Tensor, x: torch.Tensor,
                       regularizer: Callable[[Weights], torch.Tensor] | None = None
                       ) -> tuple[torch.Tensor, torch.Tensor]:
        """The training step's losses and gradients without a recorded graph: the explicit
        weights, backpropagation through the ReLU network written out, then the adjoint of the
        direct -> explicit map (the same numbers as autograd, in fewer operations)."""
        if regularizer is not None:
            return super().loss_and_grads(z, x, regularizer)
        X, Y, s, b = self._lists()
        with torch.no_grad():
            step = compiled(written_step) if self.compile_step else written_step
            loss, G_X, G_Y, G_s, G_b = step(self.gamma.sqrt(), X, Y, s, b, z, x)
        for params, gs in ((X, G_X), (Y, G_Y), (s, G_s), (b, G_b)):
            for param, g in zip(params, gs, strict=True):
                # autograd's layout contract (grad strides = param strides): fused optimizers
                # read the gradient as if laid out like the parameter
                param.grad = g.contiguous()
        finite = torch.isfinite(loss)
        if not finite.all():  # a diverged network: zero gradients, the others train on
            zero_failed(self.parameters(), finite)
        return loss, loss

    def _lists(self) -> tuple[list[nn.Parameter], ...]:
        """The parameters as plain lists, made once (iterating an nn.ParameterList costs
        microseconds per item, at every step)."""
        if getattr(self, "_plain", None) is None:
            self._plain = (list(self.X), list(self.Y), list(self.s), list(self.b))
        return self._plain


def written_step(sqrt_gamma: torch.Tensor, X: list[torch.Tensor], Y: list[torch.Tensor], s: list[torch.Tensor],
                 b: list[torch.Tensor], z: torch.Tensor, x: torch.Tensor) -> tuple:
    """One step's losses ``(K,)`` and the gradients of their sum with respect to X, Y, s and b:
    the explicit weights, backpropagation through the ReLU network written out, then the adjoint
    of the direct -> explicit map (a pure function of tensors, compiled under ``train.compile=on``)."""
    Ws, saved = _explicit_forward(sqrt_gamma, X, Y, s)
    loss, grads = mse_and_grads(z, x, list(zip(Ws, b, strict=True)))
    G_X, G_Y, G_s = _explicit_adjoint(sqrt_gamma, Y, saved, [g for g, _ in grads])
    return loss, G_X, G_Y, G_s, [g for _, g in grads]


def direct_to_explicit(net: WangManchesterStack) -> Weights:
    """:meth:`WangManchesterStack.explicit` by plain torch operations (autograd differentiates
    through them): the reference the hand-written adjoint is tested against."""
    Ws, _ = _explicit_forward(net.gamma.sqrt(), list(net.X), list(net.Y), list(net.s))
    return list(zip(Ws, net.b, strict=True))


def _explicit_forward(sqrt_gamma: torch.Tensor, Xs: list[torch.Tensor], Ys: list[torch.Tensor],
                      ss: list[torch.Tensor]) -> tuple[list[torch.Tensor], list[tuple]]:
    """Weights of the plain ReLU networks equal to the stacked WM networks, and what the adjoint
    needs. With u_l = sqrt2 Psi_l^-1 N_l h_l + b_l and h_{l+1} = sqrt2 M_l^T Psi_l relu(u_l)
    (eq. 5; h_0 = sqrt(gamma) z, x = sqrt(gamma) N_L h_L + b_L):

    W_0 = sqrt(2 gamma) Psi_0^-1 N_0;  W_l = sqrt2 Psi_l^-1 N_l C_l;  W_L = sqrt(gamma) N_L C_L,
    where C_l = sqrt2 M_{l-1}^T Psi_{l-1} maps the previous relu to h_l. In terms of
    :func:`_cayley_solve`'s P and Q (N = -2Q, M = 2P - I), with the scalars folded into vectors:

    W_l = diag(rho_l) Q_l C_l,  rho_l = -2 sqrt2 / psi_l (rho_L = -2 sqrt(gamma)),
    C_{l+1} = (P_l^T - I/2) diag(c_l),  c_l = 2 sqrt2 psi_l,  and C_0 = sqrt(gamma) I.
    """
    sg = sqrt_gamma.view(-1, 1, 1)
    L = len(Xs)
    Ws: list[torch.Tensor] = []
    saved: list[tuple] = []
    C = None  # None stands for sqrt(gamma) I (the input layer)
    for i in range(L):
        P, Q = _cayley_solve(Xs[i], Ys[i])
        QC = sg * Q if C is None else torch.bmm(Q, C)
        if i < L - 1:
            psi = torch.exp(ss[i])  # (K, d)
            rho = ((-2.0 * SQRT2) / psi).unsqueeze(-1)
            c = (2.0 * SQRT2) * psi
            W = QC * rho
            saved.append((P, Q, C, rho, c, W))
            C = torch.sub(P.transpose(-1, -2), _eye(P), alpha=0.5) * c.unsqueeze(-2)
        else:
            rho = -2.0 * sg
            W = QC * rho
            saved.append((P, Q, C, rho, None, W))
        Ws.append(W)
    return Ws, saved


def _explicit_adjoint(sqrt_gamma: torch.Tensor, Ys: list[torch.Tensor], saved: list[tuple],
                      G_Ws: list[torch.Tensor | None]) -> tuple[list, list, list]:
    """Reverse-mode derivative of :func:`_explicit_forward`: from the gradients ``G_W`` of the
    weights to those of ``X, Y, s`` (G_* are gradients, ' is the transpose). Per layer, backwards:

      W = diag(rho) Q C:            G_Q = diag(rho) G_W C',   G_C = Q' diag(rho) G_W;
      C_next = (P' - I/2) diag(c):  G_P = (G_Cnext diag(c))';
      s (through rho and c):        G_s = colsum(G_Cnext * C_next) - rowsum(G_W * W);
      Q = P Y':                     G_P += G_Q Y,             G_Y = G_Q' P;
      P = A^-1, A = I + Z':         G_A = -H with H = P' G_P P';
      Z' = X' - X + Y'Y:            G_X = H - H',             G_Y -= Y (H + H').
    """
    sg = sqrt_gamma.view(-1, 1, 1)
    L = len(saved)
    G_X: list[torch.Tensor | None] = [None] * L
    G_Y: list[torch.Tensor | None] = [None] * L
    G_s: list[torch.Tensor | None] = [None] * (L - 1)
    G_C = None  # gradient of the C that layer i produces (and layer i + 1 consumes)
    for i in reversed(range(L)):
        P, Q, C, rho, c, W = saved[i]
        G_W = G_Ws[i] if G_Ws[i] is not None else torch.zeros_like(W)
        G_QC = G_W * rho
        G_P = None
        if i < L - 1:
            G_s[i] = -(G_W * W).sum(-1)
            if G_C is not None:
                G_s[i] = G_s[i] + (G_C * saved[i + 1][2]).sum(-2)
                G_P = (G_C * c.unsqueeze(-2)).transpose(-1, -2)
        if C is None:
            G_Q, G_C = sg * G_QC, None
        else:
            G_Q = torch.bmm(G_QC, C.transpose(-1, -2))
            G_C = torch.bmm(Q.transpose(-1, -2), G_QC)
        Y = Ys[i]
        G_P = torch.bmm(G_Q, Y) if G_P is None else torch.baddbmm(G_P, G_Q, Y)
        Pt = P.transpose(-1, -2)
        H = torch.bmm(torch.bmm(Pt, G_P), Pt)
        Ht = H.transpose(-1, -2)
        G_X[i] = H - Ht
        G_Y[i] = torch.baddbmm(torch.bmm(G_Q.transpose(-1, -2), P), Y, H + Ht, alpha=-1.0)
    return G_X, G_Y, G_s


class _DirectToExplicit(torch.autograd.Function):
    """Direct parameters -> explicit weights, differentiated by :func:`_explicit_adjoint`
    instead of a recorded graph (autograd through :func:`_explicit_forward` is the reference)."""

    @staticmethod
    def forward(ctx, sqrt_gamma: torch.Tensor, L: int, *params: torch.Tensor):  # noqa: ANN001, ANN205
        Xs, Ys, ss = list(params[:L]), list(params[L:2 * L]), list(params[2 * L:])
        Ws, saved = _explicit_forward(sqrt_gamma, Xs, Ys, ss)
        ctx.sqrt_gamma, ctx.Ys, ctx.saved = sqrt_gamma, Ys, saved
        return tuple(Ws)

    @staticmethod
    @torch.autograd.function.once_differentiable
    def backward(ctx, *G_Ws: torch.Tensor):  # noqa: ANN001, ANN205
        G_X, G_Y, G_s = _explicit_adjoint(ctx.sqrt_gamma, ctx.Ys, ctx.saved, list(G_Ws))
        return (None, None, *G_X, *G_Y, *G_s)


def structural_log_multipliers(gamma: float, ss: list[np.ndarray]) -> list[np.ndarray]:
    """The logarithms of LipSDP-Neuron multipliers under which a WM network satisfies the LMI at
    rho = gamma^2: T_l = gamma Psi_l^2 for hidden layer l (Psi_l = diag(exp(s_l))), so
    log T_l = log gamma + 2 s_l (logarithms: a trained s of several hundred would overflow e^2s,
    while bench.certificates.lipsdp's rescalings bring T back into range).

    Why: for one sandwich layer, with du = sqrt2 Psi^-1 N dh and dh' = sqrt2 M^T Psi dx for *any*
    dx (M M^T + N N^T = I from the Cayley transform), and v = Psi dx,

        |dh|^2 - |dh'|^2 - 2 dx^T Psi^2 (du - dx) = |dh - sqrt2 N^T v|^2 >= 0.

    Summed over the layers (dh_0 = sqrt(gamma) dz) and times gamma, with |sqrt(gamma) N_L dh_L| <=
    sqrt(gamma) |dh_L| for the output layer, this is

        gamma^2 |dz|^2 - |W_L dx_L|^2 - sum_l 2 dx_l^T (gamma Psi_l^2) (W_{l-1} dx_{l-1} - dx_l) >= 0

    for all (dz, dx_1, ..., dx_L): M(gamma^2, T) <= 0 in bench.certificates.lipsdp's notation. The LMI holds
    with equality in some directions, so bench.certificates.lipsdp verifies it at a rho slightly above."""
    return [np.log(float(gamma)) + 2.0 * np.asarray(s, dtype=np.float64) for s in ss]
