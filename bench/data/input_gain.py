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


def learn_input_gain(x_aut: np.ndarray, z_aut: np.ndarray, x: np.ndarray, xdot: np.ndarray, y: np.ndarray,
                     u: np.ndarray, A: np.ndarray, B: np.ndarray, settings: GainSettings, seed: int) -> InputGain:
    """Psi from samples: autonomous pairs ``(x_aut, z_aut)`` (N1, n), (N1, n_z); input-driven
    samples ``x, xdot (N2, n)``, ``y (N2, p)``, ``u (N2, m)``. Full-batch Adam, float64, seeded."""
    import torch

    f64 = torch.float64
    gen = torch.Generator().manual_seed(int(seed))
    n, n_z, m = x.shape[1], z_aut.shape[1], u.shape[1]
    x_shift, x_scale = x_aut.mean(0), np.where(x_aut.std(0) > 0, x_aut.std(0), 1.0)
    z_shift, z_scale = z_aut.mean(0), np.where(z_aut.std(0) > 0, z_aut.std(0), 1.0)
    tensors = [torch.as_tensor(a, dtype=f64) for a in (x_aut, z_aut, x, xdot, y, u, A, B.reshape(n_z, -1),
                                                       x_shift, x_scale, z_shift, z_scale)]
    Xa, Za, X, Xd, Y, U, At, Bt, xs, xc, zs, zc = tensors

    def mlp(widths: list[int]) -> torch.nn.Sequential:
        layers: list[torch.nn.Module] = []
        for i in range(len(widths) - 1):
            lin = torch.nn.Linear(widths[i], widths[i + 1], dtype=f64)
            bound = 1.0 / np.sqrt(widths[i])
            with torch.no_grad():
                lin.weight.uniform_(-bound, bound, generator=gen)
                lin.bias.uniform_(-bound, bound, generator=gen)
            layers += [lin, torch.nn.Tanh()]
        return torch.nn.Sequential(*layers[:-1])

    T_net = mlp([n, *settings.hidden, n_z])
    psi_net = mlp([n_z, *settings.hidden, n_z * m])

    def T(v: torch.Tensor) -> torch.Tensor:  # physical x -> physical z
        return T_net((v - xs) / xc) * zc + zs

    def T_and_rate(v: torch.Tensor, vdot: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """T_phi(v) and dT_phi/dx(v) vdot, the tangent carried through the layers."""
        h, dh = (v - xs) / xc, vdot / xc
        linears = [lin for lin in T_net if isinstance(lin, torch.nn.Linear)]
        for i, lin in enumerate(linears):
            h, dh = lin(h), dh @ lin.weight.T
            if i < len(linears) - 1:
                h = torch.tanh(h)
                dh = (1.0 - h * h) * dh
        return h * zc + zs, dh * zc

    def psi(z: torch.Tensor) -> torch.Tensor:
        return psi_net((z - zs) / zc).reshape(*z.shape[:-1], n_z, m)

    lin_scale = float(((Za @ At.T) ** 2).sum(-1).mean().clamp_min(1e-12))  # the size of z' (A z)
    opt = torch.optim.Adam([*T_net.parameters(), *psi_net.parameters()], lr=settings.lr)
    for _ in range(settings.steps):
        opt.zero_grad()
        fit = (((T(Xa) - Za) / zc) ** 2).sum(-1).mean()
        z, zdot = T_and_rate(X, Xd)
        z_near = z + settings.noise * zc * torch.randn(z.shape, generator=gen, dtype=f64)
        residual = zdot - z @ At.T - Y @ Bt.T - (psi(z_near) @ U[..., None])[..., 0]
        loss = fit + (residual ** 2).sum(-1).mean() / lin_scale
        loss.backward()
        opt.step()
    weights = tuple((lin.weight.detach().numpy().copy(), lin.bias.detach().numpy().copy())
                    for lin in psi_net if isinstance(lin, torch.nn.Linear))
    if not all(np.all(np.isfinite(a)) for W, b in weights for a in (W, b)):
        raise FloatingPointError("kkl.input_mode=affine: the input gain's training diverged (lower kkl.affine_lr)")
    return InputGain(weights, z_shift, z_scale, m)
