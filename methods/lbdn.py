"""Wang–Manchester Lipschitz-bounded networks (paper Definitions 1 and 2), stacked.

Free ("direct") parameters per sandwich layer l (input width c, output width d):
``X (K, d, d), Y (K, c, d), s (K, d), b (K, d)``; the output half-sandwich layer has
``X (K, n, n), Y (K, c, n), b (K, n)``. One pure function, :func:`direct_to_explicit`, maps them
to the weights of the equivalent plain ReLU network; training differentiates through it at every
step (nothing is cached across optimizer steps).
"""

from __future__ import annotations

import math

import torch
from torch import nn

from methods.relu_net import Weights


def cayley(X: torch.Tensor, Y: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """The Cayley transform of eq. (5): ``M = [(I+Z)^-1 (I-Z)]^T``, ``N = [-2 Y (I+Z)^-1]^T``,
    with ``Z = X - X^T + Y^T Y``. Batched over the leading axis; solves, never inverses.

    (I+Z)^-1 and (I-Z) commute, so M = (I+Z^T)^-1 (I-Z^T) and N = -2 (I+Z^T)^-1 Y^T: one solve
    with the matrix I + Z^T and the right-hand sides [I - Z^T, Y^T] side by side.

    Shapes: ``X (K, d, d)``, ``Y (K, c, d)`` -> ``M (K, d, d)``, ``N (K, d, c)``.
    """
    d = X.shape[-1]
    eye = torch.eye(d, dtype=X.dtype, device=X.device).expand_as(X)
    Zt = (X - X.transpose(-1, -2) + Y.transpose(-1, -2) @ Y).transpose(-1, -2)
    sol = torch.linalg.solve(eye + Zt, torch.cat([eye - Zt, Y.transpose(-1, -2)], dim=-1))
    return sol[..., :d], -2.0 * sol[..., d:]


class WangManchesterStack(nn.Module):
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

    def init_member(self, k: int, gen: torch.Generator, out_bias: torch.Tensor) -> None:
        """Initialize network k: [X; Y] Glorot-normal (as RobustNeuralNetworks.jl), s = 0
        (Psi = I), hidden biases U(-1/sqrt(c), 1/sqrt(c)), output bias = ``out_bias``."""
        with torch.no_grad():
            for i, (c, d) in enumerate(zip(self.widths[:-1], self.widths[1:], strict=False)):
                std = math.sqrt(2.0 / (c + 2 * d))
                self.X[i][k] = std * torch.randn(d, d, generator=gen, dtype=torch.float64)
                self.Y[i][k] = std * torch.randn(c, d, generator=gen, dtype=torch.float64)
                if i < len(self.widths) - 2:
                    bound = 1.0 / math.sqrt(c)
                    u = torch.rand(d, generator=gen, dtype=torch.float64)
                    self.b[i][k] = (2 * u - 1) * bound
                    self.s[i][k] = 0.0
                else:
                    self.b[i][k] = out_bias

    def explicit(self) -> Weights:
        return direct_to_explicit(self)


def direct_to_explicit(net: WangManchesterStack) -> Weights:
    """Weights of the plain ReLU networks equal to the stacked WM networks.

    With u_l = sqrt2 Psi_l^-1 N_l h_l + b_l and h_{l+1} = sqrt2 M_l^T Psi_l relu(u_l):
    W_0 = sqrt(2 gamma) Psi_0^-1 N_0;  W_l = 2 Psi_l^-1 N_l M_{l-1}^T Psi_{l-1};
    W_L = sqrt(2 gamma) N_L M_{L-1}^T Psi_{L-1}.
    """
    sqrt_gamma = net.gamma.sqrt().view(-1, 1, 1)
    sqrt2 = math.sqrt(2.0)
    L = len(net.widths) - 1
    eye = torch.eye(net.widths[0], dtype=torch.float64, device=net.gamma.device)
    carry = sqrt_gamma * eye  # the linear map from the last relu (or the input) to h^l
    weights: Weights = []
    for i in range(L):
        M, N = cayley(net.X[i], net.Y[i])
        if i < L - 1:
            psi = torch.exp(net.s[i])  # (K, d)
            weights.append((sqrt2 * (N / psi.unsqueeze(-1)) @ carry, net.b[i]))
            carry = sqrt2 * M.transpose(-1, -2) * psi.unsqueeze(-2)  # sqrt2 M^T Psi
        else:
            weights.append((sqrt_gamma * (N @ carry), net.b[i]))
    return weights
