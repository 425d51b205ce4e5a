"""The learned input gain Psi of the input-affine KKL observer (``kkl.input_mode=affine``).

For an input-affine plant x' = f(x) + g(x) u with the KKL map T of its autonomous part
(dT/dx f = A T + B h), z = T(x) obeys z' = A z + B y + dT/dx g u: the observer
z' = A z + B y + Psi(z) u with Psi(T(x)) = dT/dx(x) g(x) keeps z = T(x) under any input (Woelk,
Morris & Tang 2026). Neither T nor g is known here; both enter through data:

- T_phi, a tanh MLP x -> z, matches the linear filter's state on the autonomous trajectories after
  the burn-in (where z = T(x)), and
- on the input-driven trajectories, the residual of the observer's ODE along the data,
  dT_phi/dx(x) x' - A T_phi(x) - B y - Psi(T_phi(x)) u, is driven to zero by Psi, a tanh MLP
  z -> (n_z, m), and T_phi together (x' by central differences of the sampled states, the
  "state measurements" of their training set; dT_phi/dx x' carried through the layers beside
  the forward pass, d tanh(a) = (1 - tanh(a)^2) da).

Both losses are scaled to be dimensionless (by the spread of z, and the size of A z). Psi is
evaluated at z perturbed by ``noise`` times its spread (a fresh draw per step): it is fitted on the
n-dimensional set T(X) inside the n_z-dimensional space of z, and the observer's state leaves that
set by its errors; unperturbed, Psi is unconstrained just off it, and the observer can end farther
from T(x) than the linear filter that ignores u (``tests/test_inputs.py`` checks a linear
oscillator, where T and Psi are known). The observer
then runs z_{k+1} = Ad z_k + Bd y_k + Gd Psi(z_k) u_k (the input term held over the step like y,
Gd = int_0^dt e^{A s} ds), and the method's own network (any design) learns T_dagger on its states,
as in the other modes. This is the suite's documented equivalent of their training, which the
paper does not spell out step by step: a physics-informed fit of the forward map (as Niazi et al.
2025 for autonomous systems) with the input term learned from the same residual.
"""

from __future__ import annotations

import os
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from bench.store.seal import seal, sealed


@dataclass(frozen=True)
class InputGain:
    """Psi(z) as numpy weights of a tanh MLP on standardized z: ``(..., n_z) -> (..., n_z, m)``."""

    weights: tuple[tuple[np.ndarray, np.ndarray], ...]
    z_shift: np.ndarray
    z_scale: np.ndarray
    m: int

    def __call__(self, z: np.ndarray) -> np.ndarray:
        h = (np.asarray(z, float) - self.z_shift) / self.z_scale
        for i, (W, b) in enumerate(self.weights):
            h = h @ W.T + b
            if i < len(self.weights) - 1:
                h = np.tanh(h)
        return h.reshape(*h.shape[:-1], -1, self.m)

    def driven(self, G: np.ndarray) -> Callable[[np.ndarray, np.ndarray], np.ndarray]:
        """``(z, u) -> G Psi(z) u`` for batches ``(b, n_z)``, ``(b, m)``: the input term of the
        observer's step, with the standardization folded into the first layer and, for one input,
        ``G`` into the last (the same map to round-off, with fewer products a step)."""
        (W0, b0), *rest = self.weights
        W0s = W0 / self.z_scale
        layers = [(W0s.T.copy(), b0 - W0s @ self.z_shift)] + [(W.T.copy(), b) for W, b in rest]
        n_z = G.shape[1]
        if self.m == 1:
            W_last, b_last = layers[-1]
            layers[-1] = ((W_last @ G.T).copy(), G @ b_last)

        def term(z: np.ndarray, u: np.ndarray) -> np.ndarray:
            h = z
            for W, b in layers[:-1]:
                h = np.tanh(h @ W + b)
            W, b = layers[-1]
            h = h @ W + b
            if self.m == 1:
                return h * u
            return np.einsum("bij,bj->bi", h.reshape(len(h), n_z, self.m), u) @ G.T

        return term

    def arrays(self) -> dict[str, np.ndarray]:
        """The arrays ``save`` writes (``input_gain.npz``): W0, b0, ..., z_shift, z_scale, m."""
        out = {f"{k}{i}": a for i, (W, b) in enumerate(self.weights) for k, a in (("W", W), ("b", b))}
        return {**out, "z_shift": self.z_shift, "z_scale": self.z_scale, "m": np.array(self.m)}

    @classmethod
    def from_arrays(cls, arrays: dict[str, np.ndarray], n_z: int, m: int) -> InputGain:
        """Read back :meth:`arrays`, checked: float64, finite, the layers chaining from n_z to n_z * m."""
        layers = []
        while f"W{len(layers)}" in arrays:
            i = len(layers)
            layers.append((np.asarray(arrays[f"W{i}"]), np.asarray(arrays[f"b{i}"])))
        gain = cls(tuple(layers), np.asarray(arrays["z_shift"]), np.asarray(arrays["z_scale"]), int(arrays["m"]))
        widths = [n_z] + [W.shape[0] for W, _ in layers]
        ok = (layers and gain.m == m and widths[-1] == n_z * m and gain.z_shift.shape == gain.z_scale.shape == (n_z,)
              and all(W.shape == (widths[i + 1], widths[i]) and b.shape == (widths[i + 1],)
                      for i, (W, b) in enumerate(layers))
              and all(a.dtype == np.float64 and np.all(np.isfinite(a)) for a in gain.arrays().values() if a.ndim))
        if not ok:
            raise ValueError("input_gain.npz: not an input gain of this run's filter (shapes, dtype or values)")
        return gain

    def key(self) -> tuple:
        return tuple(a.tobytes() for a in self.arrays().values())


def read_gain(cache_dir: Path | None, key: str, n_z: int, m: int) -> InputGain | None:
    """A Psi learned before, from the cache: only if its entry is sealed by this user's runs
    (:mod:`bench.store.seal`) for this key and it is a gain of this filter (:meth:`InputGain.from_arrays`)."""
    path = None if cache_dir is None else Path(cache_dir) / f"gain-{key}.npz"
    if path is None or not path.exists():
        return None
    try:
        with np.load(path, allow_pickle=False) as f:
            arrays = {k: f[k] for k in f.files}
        tag = str(arrays.pop("seal"))
        if not sealed(tag, key, *(arrays[k].tobytes() for k in sorted(arrays))):
            return None
        return InputGain.from_arrays(arrays, n_z, m)
    except (OSError, ValueError, KeyError, EOFError):  # torn, foreign or not a gain: learned again
        return None


def write_gain(cache_dir: Path | None, key: str, gain: InputGain) -> None:
    """Keep a learned Psi in the cache (sealed; written whole or not at all)."""
    if cache_dir is None:
        return
    arrays = gain.arrays()
    path = Path(cache_dir) / f"gain-{key}.npz"
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    with open(tmp, "wb") as fh:
        np.savez(fh, **arrays, seal=np.array(seal(key, *(arrays[k].tobytes() for k in sorted(arrays)))))
    os.replace(tmp, path)


@dataclass(frozen=True)
class GainSettings:
    """How Psi is learned (``kkl.affine_*``)."""

    hidden: tuple[int, ...] = (32, 32)
    steps: int = 1000
    lr: float = 3e-3
    samples: int = 3000
    noise: float = 0.05


def central_differences(x: np.ndarray, dt: float) -> np.ndarray:
    """x' on the grid of step dt, ``(k, T, n)``: central differences inside, one-sided at the ends."""
    return np.gradient(x, dt, axis=1)


@dataclass(frozen=True)
class GainProblem:
    """What one Psi is fitted to (:func:`learn_input_gains`): autonomous pairs ``x_aut (N1, n)``,
    ``z_aut (N1, n_z)``; input-driven samples ``x, xdot (N2, n)``, ``y (N2, p)``, ``u (N2, m)``;
    the filter's ``A (n_z, n_z)`` and ``B``; the seed of its initial weights and perturbations."""

    x_aut: np.ndarray
    z_aut: np.ndarray
    x: np.ndarray
    xdot: np.ndarray
    y: np.ndarray
    u: np.ndarray
    A: np.ndarray
    B: np.ndarray
    seed: int

    def shape(self) -> tuple[int, ...]:
        """What problems must share to be learned in one stack."""
        return (*self.x_aut.shape, *self.z_aut.shape, *self.x.shape, *self.y.shape, *self.u.shape)


def learn_input_gain(x_aut: np.ndarray, z_aut: np.ndarray, x: np.ndarray, xdot: np.ndarray, y: np.ndarray,
                     u: np.ndarray, A: np.ndarray, B: np.ndarray, settings: GainSettings, seed: int) -> InputGain:
    """Psi from samples (see :class:`GainProblem`): a stack of one."""
    gain = learn_input_gains([GainProblem(x_aut, z_aut, x, xdot, y, u, A, B, seed)], settings)[0]
    if isinstance(gain, Exception):
        raise gain
    return gain


def learn_input_gains(problems: list[GainProblem], settings: GainSettings) -> list[InputGain | Exception]:
    """Psi for each of ``problems`` (of one :meth:`GainProblem.shape`), trained together as one
    stack: every member's layers are one slice of stacked weights, each member draws its initial
    weights and perturbations from its own seeded generator, and the loss is the members' sum, so
    each member's gradient and Adam step are its own (full-batch Adam, float64). A member whose
    training diverged is a ``FloatingPointError`` in its place."""
    import torch

    if len({p.shape() for p in problems}) != 1:
        raise ValueError("learn_input_gains: the problems of one stack must share their shapes")
    f64 = torch.float64
    K = len(problems)
    gens = [torch.Generator().manual_seed(int(p.seed)) for p in problems]
    n, n_z, m = problems[0].x.shape[1], problems[0].z_aut.shape[1], problems[0].u.shape[1]

    def spread(a: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        return a.mean(0), np.where(a.std(0) > 0, a.std(0), 1.0)

    def stacked(arrays: list[np.ndarray]) -> torch.Tensor:
        return torch.as_tensor(np.stack(arrays), dtype=f64)

    x_spread, z_spread = [spread(p.x_aut) for p in problems], [spread(p.z_aut) for p in problems]
    Xa, Za, X, Xd, Y, U = (stacked([getattr(p, k) for p in problems]) for k in ("x_aut", "z_aut", "x", "xdot", "y", "u"))
    At = stacked([p.A for p in problems])
    Bt = stacked([p.B.reshape(n_z, -1) for p in problems])
    xs, xc = (stacked([s[j] for s in x_spread])[:, None] for j in (0, 1))
    zs, zc = (stacked([s[j] for s in z_spread])[:, None] for j in (0, 1))

    def mlp(widths: list[int]) -> list[tuple[torch.Tensor, torch.Tensor]]:
        """Stacked layers ``(W (K, out, in), b (K, 1, out))``, each member initialized as
        ``torch.nn.Linear`` is, by its own generator (weight, then bias, layer by layer)."""
        layers = []
        for i in range(len(widths) - 1):
            W = torch.empty(K, widths[i + 1], widths[i], dtype=f64)
            b = torch.empty(K, 1, widths[i + 1], dtype=f64)
            bound = 1.0 / np.sqrt(widths[i])
            for k, gen in enumerate(gens):
                W[k].uniform_(-bound, bound, generator=gen)
                b[k].uniform_(-bound, bound, generator=gen)
            layers.append((W.requires_grad_(), b.requires_grad_()))
        return layers

    T_net = mlp([n, *settings.hidden, n_z])
    psi_net = mlp([n_z, *settings.hidden, n_z * m])

    def forward(layers: list[tuple[torch.Tensor, torch.Tensor]], h: torch.Tensor) -> torch.Tensor:
        for i, (W, b) in enumerate(layers):
            h = torch.baddbmm(b, h, W.transpose(1, 2))
            if i < len(layers) - 1:
                h = torch.tanh(h)
        return h

    def T(v: torch.Tensor) -> torch.Tensor:  # physical x -> physical z
        return forward(T_net, (v - xs) / xc) * zc + zs

    def T_and_rate(v: torch.Tensor, vdot: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """T_phi(v) and dT_phi/dx(v) vdot, the tangent carried through the layers."""
        h, dh = (v - xs) / xc, vdot / xc
        for i, (W, b) in enumerate(T_net):
            h, dh = torch.baddbmm(b, h, W.transpose(1, 2)), torch.bmm(dh, W.transpose(1, 2))
            if i < len(T_net) - 1:
                h = torch.tanh(h)
                dh = (1.0 - h * h) * dh
        return h * zc + zs, dh * zc

    def psi(z: torch.Tensor) -> torch.Tensor:
        return forward(psi_net, (z - zs) / zc).reshape(*z.shape[:-1], n_z, m)

    lin_scale = ((torch.bmm(Za, At.transpose(1, 2)) ** 2).sum(-1).mean(-1).clamp_min(1e-12))  # the size of z' (A z)
    params = [t for layer in (*T_net, *psi_net) for t in layer]
    opt = torch.optim.Adam(params, lr=settings.lr)
    for _ in range(settings.steps):
        opt.zero_grad()
        fit = (((T(Xa) - Za) / zc) ** 2).sum(-1).mean(-1)
        z, zdot = T_and_rate(X, Xd)
        draws = torch.stack([torch.randn(z.shape[1:], generator=gen, dtype=f64) for gen in gens])
        z_near = z + settings.noise * zc * draws
        residual = (zdot - torch.bmm(z, At.transpose(1, 2)) - torch.bmm(Y, Bt.transpose(1, 2))
                    - (psi(z_near) * U[..., None, :]).sum(-1))  # Psi(z) u, sample by sample
        loss = fit + (residual ** 2).sum(-1).mean(-1) / lin_scale
        loss.sum().backward()
        opt.step()
    out: list[InputGain | Exception] = []
    for k in range(K):
        weights = tuple((W[k].detach().numpy().copy(), b[k, 0].detach().numpy().copy()) for W, b in psi_net)
        if all(np.all(np.isfinite(a)) for W, b in weights for a in (W, b)):
            out.append(InputGain(weights, z_spread[k][0], z_spread[k][1], m))
        else:
            out.append(FloatingPointError("kkl.input_mode=affine: the input gain's training diverged "
                                          "(lower kkl.affine_lr)"))
    return out
