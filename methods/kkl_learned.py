"""``kkl_learned``: the KKL observer with its filter (A, B) learned jointly with the map T_dagger.

The paper keeps (A, B) fixed and learns T_dagger only; here both are trained by backpropagation
through the filter. The filter is the task's, in real block-diagonal form, and stays Hurwitz for
every value of its parameters: each real pole is a = -exp(rho), each complex pair the block
[[sigma, omega], [-omega, sigma]] with sigma = -exp(rho) (its eigenvalues sigma -/+ i omega); B is
free. It is initialized from the task's filter (a diagonal A as it is; another A by the real
Schur-like block form of its eigendecomposition, ``scipy.linalg.cdf2rdf``, B transformed with it:
the same filter in other coordinates). With ``kkl.input_mode=filter`` the input's filter joins
the output's, one block-diagonal A driven by (y, u), B initialized block-diagonal and then free.

The recursion is the exact zero-order hold the data's filter runs (``bench.data.kkl``): per mode
mu (a real pole, or sigma - i omega for a pair written as w = z_1 + i z_2),
w_{k+1} = e^{mu h} w_k + (e^{mu h} - 1) / mu (c . v_k), from w_0 = 0, in closed form, so the
gradient reaches rho, omega and B (:meth:`BlockFilter.window`: on the grid the warm-up as one
sum and the window as one lower-triangular kernel; on a recording's own time stamps one
cumulative sum). An estimate runs the learned pair through the suite's filter (``bench.data.kkl.KKLFilter``).

Training (``method.steps`` Adam steps, cosine-annealed to a hundredth; the map's rate
``method.lr``, the filter's ``method.lr_filter``) draws ``method.batch`` windows per step: each
runs the filter from z = 0 over ``method.warmup`` instants (the filter's own burn-in: null takes
five time constants of the slowest pole of the task's filter) and then ``method.window``
instants, whose states on the training side of the validation split are scored by the squared
error summed over the states, as the paper's loss (eq. 10). The gradient is thereby truncated to
a window and its warm-up; an estimate runs the filter over the whole trajectory from z = 0, as
every KKL observer. ``method.lr_filter=0`` keeps the task's filter: the observer is then the
fixed-filter KKL observer with a map trained on windows. The map is the mlp's ReLU network or the
Wang-Manchester network of prior bound gamma (``method.map``); its plain weights are saved as
``weights.npz``, the filter as ``filter.npz`` (arrays only) and ``filter.json`` (its poles and
H2 norm, learned and initial).
"""

from __future__ import annotations

import json
import math
import time
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any, ClassVar, Literal

import numpy as np

from bench.data.datasets import Dataset, stream
from bench.data.kkl import KKLFilter, h2_norm, recorded_steps
from bench.records import ConfigError, at_least, check_widths, nonneg, positive, setting
from methods.base import BuildContext, FitReport, MethodConfig, Observer
from methods.sequence import trajectory_errors

if TYPE_CHECKING:
    import torch

STREAM_WINDOWS = 17  # the training windows' draws (bench.data.datasets.stream)
STREAM_MAP = 18  # the map's initialization


@dataclass(frozen=True, kw_only=True)
class KKLLearnedConfig(MethodConfig):
    """``method=kkl_learned``: the map's kind and size, and the joint training's keys."""

    name: ClassVar[str] = "kkl_learned"
    trains: ClassVar[bool] = True
    input_modes: ClassVar[tuple[str, ...]] = ("ignore", "filter")  # kkl.input_mode values it learns
    map: Literal["mlp", "wm"] = setting("mlp", doc="the map T_dagger: a plain ReLU network, or the "
                                        "Wang-Manchester network of prior Lipschitz bound method.gamma")
    gamma: float = positive(10.0, "map=wm: the prior Lipschitz bound (the YAML sets it to the top-level gamma)")
    hidden: list[int] = setting([8, 8], ge=1, doc="the map's hidden widths")
    window: int = at_least(1, 128, "scored instants per training window")
    warmup: int | None = setting(None, ge=0, doc="instants the filter runs from z = 0 before each window "
                                 "(null: five time constants of the slowest pole of the task's filter)")
    steps: int = at_least(1, 1500, "Adam steps")
    batch: int = at_least(1, 16, "windows per step")
    lr: float = positive(1e-2, "the map's Adam learning rate (annealed by a cosine to a hundredth of it)")
    lr_filter: float = nonneg(1e-2, "the filter's (rho, omega, B) Adam learning rate (0: the task's filter, kept)")

    def check(self, key: str) -> None:
        check_widths(f"{key}.hidden", self.hidden)

    @property
    def learns_from_trajectories(self) -> bool:
        return True  # the states of every instant of its windows

    def build(self, ctx: BuildContext) -> KKLLearnedObserver:
        return KKLLearnedObserver(ctx.system, ctx.kkl, ctx.seed, self)


# --- the filter ----------------------------------------------------------------------------------

def block_form(A: np.ndarray, B: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(real poles ``(n_r,)``, complex pairs ``(n_c, 2)`` as (sigma, omega), B in the blocks'
    coordinates ``(n_z, p)``: the real poles' rows, then each pair's two rows): a diagonal A as it
    is; any other diagonalizable Hurwitz A through ``scipy.linalg.cdf2rdf``."""
    from scipy.linalg import cdf2rdf

    B = B.reshape(A.shape[0], -1)
    if np.count_nonzero(A - np.diag(np.diag(A))) == 0:
        return np.diag(A).copy(), np.zeros((0, 2)), B.copy()
    lam, V = np.linalg.eig(A)
    order = np.argsort(np.abs(lam.imag) > 0, kind="stable")  # the real poles first, pairs adjacent
    lam, V = lam[order], V[:, order]
    D, Vr = cdf2rdf(lam, V)
    Bt = np.linalg.solve(Vr, B)
    n_r = int(np.sum(lam.imag == 0))
    real = np.diag(D)[:n_r].copy()
    pairs = np.array([[D[i, i], D[i, i + 1]] for i in range(n_r, len(lam), 2)]).reshape(-1, 2)
    return real, pairs, Bt


def block_matrix(real: np.ndarray, pairs: np.ndarray) -> np.ndarray:
    """The real block-diagonal A of ``block_form``'s poles."""
    n_r = len(real)
    A = np.zeros((n_r + 2 * len(pairs),) * 2)
    A[np.arange(n_r), np.arange(n_r)] = real
    for j, (s, w) in enumerate(pairs):
        i = n_r + 2 * j
        A[i:i + 2, i:i + 2] = [[s, w], [-w, s]]
    return A


class BlockFilter:
    """The learned filter's parameters (torch, float64): ``rho_r`` (real poles -exp(rho_r)),
    ``rho_c``, ``omega`` (pairs -exp(rho_c) +/- i omega) and ``B (n_z, p)``."""

    def __init__(self, real: np.ndarray, pairs: np.ndarray, B: np.ndarray) -> None:
        import torch

        if np.any(real >= 0) or np.any(pairs[:, 0] >= 0):
            raise ConfigError("kkl.A: method=kkl_learned needs a Hurwitz A (every pole's real part below 0)")
        f64 = torch.float64
        self.rho_r = torch.tensor(np.log(-real), dtype=f64, requires_grad=True)
        self.rho_c = torch.tensor(np.log(-pairs[:, 0]), dtype=f64, requires_grad=True)
        self.omega = torch.tensor(pairs[:, 1].copy(), dtype=f64, requires_grad=True)
        self.B = torch.tensor(B, dtype=f64, requires_grad=True)
        self.n_r, self.n_c = len(real), len(pairs)

    @classmethod
    def from_arrays(cls, arrays: dict[str, np.ndarray]) -> BlockFilter:
        """The filter :meth:`arrays` saved, its parameters as they were."""
        import torch

        flt = cls(np.zeros(0) - 1.0, np.zeros((0, 2)), np.zeros((1, 1)))
        for k, a in arrays.items():
            setattr(flt, k, torch.tensor(a, dtype=torch.float64))
        flt.n_r, flt.n_c = len(arrays["rho_r"]), len(arrays["rho_c"])
        return flt

    def parameters(self) -> list[torch.Tensor]:
        return [self.rho_r, self.rho_c, self.omega, self.B]

    def modes(self) -> tuple[torch.Tensor, torch.Tensor]:
        """Each mode's mu ``(n_r + n_c,)`` and input row c ``(n_r + n_c, p)``: a real pole's w is
        its state; a pair's w = z_1 + i z_2 obeys w' = (sigma - i omega) w + (b_1 + i b_2) . v
        (complex tensors where there are pairs, real ones otherwise)."""
        import torch

        if self.n_c == 0:
            return -torch.exp(self.rho_r), self.B
        mu = torch.cat([torch.complex(-torch.exp(self.rho_r), torch.zeros_like(self.rho_r)),
                        torch.complex(-torch.exp(self.rho_c), -self.omega)])
        Bc = self.B[self.n_r:].reshape(self.n_c, 2, self.B.shape[1])
        c = torch.cat([torch.complex(self.B[:self.n_r], torch.zeros_like(self.B[:self.n_r])),
                       torch.complex(Bc[:, 0], Bc[:, 1])])
        return mu, c

    def real_state(self, w: torch.Tensor) -> torch.Tensor:
        """The modes' states ``(..., n_r + n_c)`` as the real block form's ``(..., n_z)``."""
        import torch

        if self.n_c == 0:
            return w
        pairs = torch.stack([w[..., self.n_r:].real, w[..., self.n_r:].imag], dim=-1).flatten(-2)
        return torch.cat([w[..., :self.n_r].real, pairs], dim=-1)

    def window(self, v: torch.Tensor, steps: torch.Tensor | float, warmup: int) -> torch.Tensor:
        """z at the instants ``warmup .. L - 1`` of windows v ``(batch, L, p)`` (the filter's
        input), the filter started at z = 0 at the window's first instant, ``(batch, L - warmup,
        n_z)``; z_k depends on v_0 .. v_{k-1}. On the grid of step ``steps`` (a float) in closed
        form: the warm-up as one sum, z_{warmup} = sum_j e^{mu h (warmup - 1 - j)} d_j, and the
        window as z_{warmup + k} = e^{mu h k} z_{warmup} + sum_{j < k} e^{mu h (k - 1 - j)} d_{warmup + j}
        (one lower-triangular kernel), d_j = (e^{mu h} - 1) / mu (c . v_j) what v_j adds to z_{j+1};
        on per-step ``steps (batch, L - 1)`` by one cumulative sum (step by step where a window's
        e^{-mu t} would leave float64's range)."""
        import torch

        mu, c = self.modes()
        d_in = torch.einsum("mp,btp->btm", c, v.to(c.dtype))  # c . v_k, (batch, L, modes)
        batch, L, n_m = d_in.shape
        W = L - warmup
        if isinstance(steps, float):
            d = d_in[:, :-1] * ((torch.exp(mu * steps) - 1) / mu)
            back = torch.arange(warmup - 1, -1, -1, dtype=torch.float64)
            start = torch.einsum("bjm,jm->bm", d[:, :warmup], torch.exp(back[:, None] * (mu * steps)[None]))
            k = torch.arange(W, dtype=torch.float64)
            lag = k[:, None] - 1 - k[None, :W - 1]  # (W, W - 1): k - 1 - j
            kernel = torch.where((lag >= 0)[..., None], torch.exp(lag.clamp(min=0)[..., None] * (mu * steps)),
                                 torch.zeros((), dtype=mu.dtype))
            w = torch.exp(k[:, None] * (mu * steps))[None] * start[:, None] + torch.einsum(
                "kjm,bjm->bkm", kernel, d[:, warmup:warmup + W - 1])
        else:  # w_k = e^{mu tau_k} sum_{j < k} e^{-mu tau_{j+1}} d_j, tau the time since the window's start
            e = torch.exp(steps[..., None] * mu)  # (batch, L - 1, modes)
            d = d_in[:, :-1] * ((e - 1) / mu)
            tau = torch.cumsum(steps, dim=1)[..., None]  # tau_{j+1}, (batch, L - 1, 1)
            if float((tau[:, -1, 0].max() * (-mu.real).max()).detach()) < 600.0:  # e^{-mu tau} in range
                partial = torch.cumsum(torch.exp(-mu * tau) * d, dim=1)
                w = torch.cat([torch.zeros(batch, 1, n_m, dtype=d.dtype), torch.exp(mu * tau) * partial], dim=1)
            else:  # a window too long for that: step by step
                ws = [torch.zeros(batch, n_m, dtype=d.dtype)]
                for j in range(L - 1):
                    ws.append(e[:, j] * ws[-1] + d[:, j])
                w = torch.stack(ws, dim=1)
            w = w[:, warmup:]
        return self.real_state(w)

    def as_kkl(self, dt: float) -> KKLFilter:
        """The learned pair as the suite's filter (``bench.data.kkl``: the exact hold the data's
        filter runs), with every input of v as one of its outputs."""
        A, B = self.matrices()
        return KKLFilter(A, B[:, 0] if B.shape[1] == 1 else B, float(dt))

    def arrays(self) -> dict[str, np.ndarray]:
        return {k: getattr(self, k).detach().numpy().copy() for k in ("rho_r", "rho_c", "omega", "B")}

    def poles(self) -> tuple[np.ndarray, np.ndarray]:
        """(real poles, pairs as (sigma, omega)) in numpy."""
        a = self.arrays()
        return -np.exp(a["rho_r"]), np.stack([-np.exp(a["rho_c"]), a["omega"]], axis=-1).reshape(-1, 2)

    def matrices(self) -> tuple[np.ndarray, np.ndarray]:
        """The real block-diagonal (A, B)."""
        real, pairs = self.poles()
        return block_matrix(real, pairs), self.arrays()["B"]


def filter_summary(flt: BlockFilter) -> dict[str, Any]:
    """The filter's poles (as complex numbers [re, im]) and its H2 norm (output z)."""
    real, pairs = flt.poles()
    A, B = flt.matrices()
    poles = [[float(a), 0.0] for a in real] + [[float(s), sign * float(w)] for s, w in pairs for sign in (1, -1)]
    return {"poles": poles, "h2_norm": h2_norm(A, B)}


# --- the observer --------------------------------------------------------------------------------

class KKLLearnedObserver(Observer):
    name = "kkl_learned"

    def __init__(self, system: Any, kkl: KKLFilter, seed: int, cfg: KKLLearnedConfig) -> None:
        super().__init__(system, kkl, seed)
        self.cfg = cfg
        self.filter: BlockFilter | None = None
        self.map_weights: list[tuple[np.ndarray, np.ndarray]] | None = None
        self.initial: dict[str, Any] = {}

    # the task's filter, in block form over (y, u)
    def _initial_pair(self) -> tuple[np.ndarray, np.ndarray]:
        kkl = self.kkl
        if kkl.mode not in KKLLearnedConfig.input_modes:
            raise ValueError(f"kkl_learned: a filter of kkl.input_mode={kkl.mode} is not learned")
        A, B = kkl.A, kkl.B.reshape(kkl.n_zy, -1)
        if kkl.A_u is None:
            return A, B
        B_u = kkl.B_u.reshape(kkl.A_u.shape[0], -1)
        A_all = np.block([[A, np.zeros((len(A), len(kkl.A_u)))], [np.zeros((len(kkl.A_u), len(A))), kkl.A_u]])
        B_all = np.block([[B, np.zeros((len(A), B_u.shape[1]))], [np.zeros((len(kkl.A_u), B.shape[1])), B_u]])
        return A_all, B_all

    def _filter_input(self, y: np.ndarray, u: np.ndarray | None) -> np.ndarray:
        """The filter's input per instant ``(..., T, p [+ m])``: the outputs, and with an input
        filter the inputs (None: zero)."""
        y = np.asarray(y, float)
        y = y[..., None] if self.system.n_y == 1 else y
        if self.kkl.A_u is None:
            return y
        u = np.zeros((*y.shape[:-1], self.kkl.n_u)) if u is None else np.asarray(u, float)
        return np.concatenate([y, u], axis=-1)

    def _warmup(self) -> int:
        if self.cfg.warmup is not None:
            return int(self.cfg.warmup)
        slowest = float(np.min(np.abs(np.linalg.eigvals(self._initial_pair()[0]).real)))
        return int(math.ceil(5.0 / slowest / self.kkl.dt))

    def _map(self, gamma: float) -> Any:
        import torch

        from methods.lbdn import WangManchesterStack
        from methods.mlp_stack import MLPStack

        n_z, n = self._initial_pair()[0].shape[0], self.system.n
        if self.cfg.map == "wm":
            return WangManchesterStack(n_z, list(self.cfg.hidden), n, torch.tensor([gamma], dtype=torch.float64))
        return MLPStack([n_z, *self.cfg.hidden, n], 1)

    def filter_states(self, t: np.ndarray | None, y: np.ndarray, u: np.ndarray | None = None) -> np.ndarray:
        """z of the learned filter, ``(batch, T, n_z)`` (or ``(T, n_z)``), from z_0 = 0 on the grid
        or on the time stamps ``t``."""
        if self.filter is None:
            raise RuntimeError(f"{self.name}: estimate() before fit()")
        v = self._filter_input(y, u)
        return self.filter.as_kkl(self.kkl.dt).filter(v[..., 0] if v.shape[-1] == 1 else v, t=t)

    def fit(self, data: Dataset) -> FitReport:
        import torch

        from bench.training.relu_net import relu_forward

        start = time.perf_counter()
        traj = data.trajectories
        if traj is None:
            raise ValueError(f"{self.name}: the data set has no training trajectories")
        A0, B0 = self._initial_pair()
        self.filter = BlockFilter(*block_form(A0, B0))
        self.initial = filter_summary(self.filter)
        warm, W = self._warmup(), self.cfg.window
        L = warm + W
        vs = [self._filter_input(y, None if traj.u is None else traj.u[j]) for j, y in enumerate(traj.y)]
        steps = [recorded_steps(t, self.kkl.dt, 1, len(t)) for t in traj.t]
        starts = [np.arange(max(len(v) - L + 1, 0)) for v in vs]
        weights = np.array([len(s) for s in starts], float)
        if weights.sum() == 0:
            raise ValueError(f"{self.name}: every training trajectory is shorter than method.warmup + method.window "
                             f"= {L} instants")
        rng = stream(self.seed, STREAM_WINDOWS)
        net = self._map(self.cfg.gamma)
        gen = torch.Generator().manual_seed(int(stream(self.seed, STREAM_MAP).integers(2**62)))
        out_bias = torch.as_tensor(np.concatenate(traj.x).mean(axis=0))
        net.init_member(0, gen, out_bias)
        groups = [{"params": list(net.parameters()), "lr": self.cfg.lr}]
        if self.cfg.lr_filter > 0:
            groups.append({"params": self.filter.parameters(), "lr": self.cfg.lr_filter})
        else:  # the task's filter, kept
            for p in self.filter.parameters():
                p.requires_grad_(False)
        opt = torch.optim.Adam(groups)
        sched = torch.optim.lr_scheduler.LambdaLR(
            opt, lambda s: 0.01 + 0.99 * 0.5 * (1 + math.cos(math.pi * min(s, self.cfg.steps) / self.cfg.steps)))
        history = []
        uniform = all(s is None for s in steps)
        for _ in range(self.cfg.steps):
            which = rng.choice(len(starts), size=self.cfg.batch, p=weights / weights.sum())
            first = [int(rng.choice(starts[j])) for j in which]
            vb = torch.as_tensor(np.stack([vs[j][s:s + L] for j, s in zip(which, first)]))
            xb = torch.as_tensor(np.stack([traj.x[j][s + warm:s + L] for j, s in zip(which, first)]))
            mask = torch.as_tensor(np.stack([~traj.held[j][s + warm:s + L] for j, s in zip(which, first)]))
            h = float(self.kkl.dt) if uniform else torch.as_tensor(np.concatenate(
                [steps[j][0, s:s + L - 1] if steps[j] is not None else np.full(L - 1, self.kkl.dt)
                 for j, s in zip(which, first)]).reshape(len(which), L - 1))
            z = self.filter.window(vb, h, warm)  # (batch, W, n_z)
            x_hat = relu_forward(z.reshape(1, -1, z.shape[-1]), net.explicit()).reshape(xb.shape)
            m = mask.to(torch.float64)[..., None]
            loss = (((x_hat - xb) ** 2) * m).sum() / m.sum().clamp(min=1.0)
            opt.zero_grad(set_to_none=True)
            loss.backward()
            opt.step()
            sched.step()
            history.append(float(loss.detach()))
        with torch.no_grad():
            self.map_weights = [(W_[0].detach().numpy().copy(), b[0].detach().numpy().copy())
                                for W_, b in net.explicit()]
        train_err, val_err = trajectory_errors(self.estimate, traj, data.k_burn)
        n_params = sum(int(p.numel()) for p in net.parameters()) + sum(
            int(p.numel()) for p in self.filter.parameters())
        return FitReport(train_mse=train_err, val_mse=val_err, n_params=n_params,
                         history={"train_loss": history}, fit_seconds=time.perf_counter() - start)

    def estimate(self, t: np.ndarray, y: np.ndarray, u: np.ndarray | None = None) -> np.ndarray:
        from bench.training.relu_net import numpy_forward

        if self.map_weights is None:
            raise RuntimeError(f"{self.name}: estimate() before fit()")
        return numpy_forward(self.filter_states(t, y, u), self.map_weights)

    def save(self, run_dir: Path) -> None:
        from bench.training.relu_net import save_weights

        assert self.filter is not None and self.map_weights is not None
        save_weights(run_dir / "weights.npz", self.map_weights)
        np.savez(run_dir / "filter.npz", **self.filter.arrays())
        (run_dir / "filter.json").write_text(json.dumps(
            {"learned": filter_summary(self.filter), "initial": self.initial}, indent=1))

    def load(self, run_dir: Path) -> None:
        from bench.training.relu_net import load_weights

        A0, B0 = self._initial_pair()
        real, pairs, B = block_form(A0, B0)
        with np.load(run_dir / "filter.npz", allow_pickle=False) as f:
            arrays = {k: np.asarray(f[k], dtype=float) for k in ("rho_r", "rho_c", "omega", "B")}
        if arrays["B"].shape != B.shape or arrays["rho_r"].shape != real.shape or arrays["rho_c"].shape != pairs[:, 0].shape:
            raise ValueError(f"{run_dir}/filter.npz: a filter of B {arrays['B'].shape} is not one of this task's "
                             f"filter (B {B.shape})")
        if not all(np.all(np.isfinite(a)) for a in arrays.values()):
            raise ValueError(f"{run_dir}/filter.npz: entries that are not finite")
        self.filter = BlockFilter.from_arrays(arrays)
        self.map_weights = load_weights(run_dir / "weights.npz")
