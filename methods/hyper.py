"""``kkl.input_mode=hyper`` (with ``method=mlp``): HyperKKL's input-conditioned decoder, their
``dyn`` design (Shaaban, Sayed, Niazi & Johansson 2026), on the suite's KKL filter.

z comes from y alone (the paper's filter); the decoder is the mlp's ReLU network whose first and
last weight matrices are corrected by the recent input past:
W(e) = W + U diag(c(e)) V, a rank-r correction whose coefficients c(e) are a linear map of e, the
last hidden state of an LSTM run over a window of the input (``kkl.hyper_*``). The coefficients
start at zero, so training starts from the plain mlp. HyperKKL also corrects a learned encoder
x -> z; here z is the linear filter's, so only the decoder is conditioned. States and z are
standardized by the training samples (as ``method.scale_states`` and ``scale_inputs``); trained
with the run's ``train.*`` optimizer, learning rate, epochs and batch size (Adam steps on
minibatches in a seeded order), in its own job. The decoder's weights depend on the input, so it
has no fixed ``weights.npz`` and no Lipschitz certificate: its rows leave those columns empty.
Without a certificate to carry, it trains and runs in single precision, as HyperKKL's own code
(half the time of double precision for the LSTM's small steps); its estimates are returned in
double.
"""

from __future__ import annotations

import time
from pathlib import Path
from typing import Any, ClassVar

import numpy as np

from bench.data.datasets import STREAM_BATCHES, STREAM_INIT, Dataset, stream
from bench.data.inputs import windows
from bench.data.kkl import KKLFilter
from bench.training.config import TrainConfig
from bench.training.train import make_optimizer
from methods.base import FitReport, Observer
from systems.base import System


def _decoder_class() -> type:
    """The torch module (defined on first use: torch is imported only where a network trains)."""
    import torch

    class HyperDecoder(torch.nn.Module):
        def __init__(self, widths: list[int], m: int, hidden: int, rank: int, gen: Any) -> None:
            super().__init__()
            real = torch.float32  # single precision: see the module docstring
            self.layers = torch.nn.ModuleList(torch.nn.Linear(a, b, dtype=real) for a, b in zip(widths, widths[1:]))
            for lin in self.layers:
                bound = 1.0 / np.sqrt(lin.in_features)
                with torch.no_grad():
                    lin.weight.uniform_(-bound, bound, generator=gen)
                    lin.bias.uniform_(-bound, bound, generator=gen)
            self.encoder = torch.nn.LSTM(m, hidden, batch_first=True, dtype=real)
            with torch.no_grad():
                for p in self.encoder.parameters():
                    p.uniform_(-1.0 / np.sqrt(hidden), 1.0 / np.sqrt(hidden), generator=gen)
            self.U, self.V = torch.nn.ParameterList(), torch.nn.ParameterList()
            for lin in (self.layers[0], self.layers[-1]):
                self.U.append(torch.nn.Parameter(torch.randn(lin.out_features, rank, generator=gen, dtype=real)
                                                 / np.sqrt(rank)))
                self.V.append(torch.nn.Parameter(torch.randn(rank, lin.in_features, generator=gen, dtype=real)
                                                 / np.sqrt(lin.in_features)))
            self.coefficients = torch.nn.Linear(hidden, 2 * rank, dtype=real)
            torch.nn.init.zeros_(self.coefficients.weight)
            torch.nn.init.zeros_(self.coefficients.bias)
            self.rank = rank

        def corrected(self, i: int, h: Any, c: Any) -> Any:
            # (W + U diag(c) V) h = W h + U (c * (V h)), per sample
            j = 0 if i == 0 else 1
            return self.layers[i](h) + ((h @ self.V[j].T) * c[:, j * self.rank:(j + 1) * self.rank]) @ self.U[j].T

        def forward(self, z: Any, w: Any) -> Any:
            _, (h_n, _) = self.encoder(w)
            c = self.coefficients(h_n[-1])
            h = torch.relu(self.corrected(0, z, c))
            for lin in self.layers[1:-1]:
                h = torch.relu(lin(h))
            return self.corrected(len(self.layers) - 1, h, c)

    return HyperDecoder


class HyperKKLObserver(Observer):
    """The KKL filter of y and HyperKKL's input-conditioned decoder (see the module docstring)."""

    fit_cache: ClassVar[str | None] = "hyper"

    name = "mlp"

    def __init__(self, system: System, kkl: KKLFilter, seed: int, hidden: list[int], train: TrainConfig) -> None:
        super().__init__(system, kkl, seed)
        self.hidden = [int(h) for h in hidden]
        self.train_cfg = train
        self.model: Any = None
        self.scales: dict[str, np.ndarray] = {}

    def _build(self) -> Any:
        import torch

        h = self.kkl.hyper
        gen = torch.Generator().manual_seed(int(stream(self.seed, STREAM_INIT).integers(2**62)))
        return _decoder_class()([self.kkl.n_z, *self.hidden, self.system.n], self.system.n_u, h.hidden, h.rank, gen)

    def fit(self, data: Dataset) -> FitReport:
        import torch

        start = time.perf_counter()
        if data.w_train is None:
            raise ValueError("input_mode=hyper: the data set has no input windows")
        real = torch.float32
        zs, zc = data.z_train.mean(0), np.where(data.z_train.std(0) > 0, data.z_train.std(0), 1.0)
        xs, xc = data.x_train.mean(0), np.where(data.x_train.std(0) > 0, data.x_train.std(0), 1.0)
        ws, wc = data.w_train.mean((0, 1)), np.where(data.w_train.std((0, 1)) > 0, data.w_train.std((0, 1)), 1.0)
        self.scales = {"z_shift": zs, "z_scale": zc, "x_shift": xs, "x_scale": xc, "w_shift": ws, "w_scale": wc}
        Z, W, X = (torch.as_tensor(a, dtype=real) for a in ((data.z_train - zs) / zc, (data.w_train - ws) / wc,
                                                             (data.x_train - xs) / xc))
        self.model = self._build()
        cfg = self.train_cfg
        opt = make_optimizer(list(self.model.parameters()), cfg)
        sched = (torch.optim.lr_scheduler.CosineAnnealingLR(opt, T_max=cfg.epochs, eta_min=cfg.lr * cfg.lr_final)
                 if cfg.schedule == "cosine" else None)  # per epoch, as the stacked training's
        order = torch.Generator().manual_seed(int(stream(self.seed, STREAM_BATCHES).integers(2**62)))
        from tqdm.auto import tqdm

        history: list[float] = []
        for _ in tqdm(range(cfg.epochs), desc="train hyper", disable=None, leave=False, mininterval=0.5):
            perm = torch.randperm(len(Z), generator=order)
            total = 0.0
            for b in range(0, len(Z), cfg.batch_size):
                idx = perm[b:b + cfg.batch_size]
                opt.zero_grad()
                loss = ((self.model(Z[idx], W[idx]) - X[idx]) ** 2).sum(-1).mean()
                loss.backward()
                opt.step()
                total += float(loss.detach()) * len(idx)
            if sched is not None:
                sched.step()
            history.append(total / len(Z))
            if not np.isfinite(history[-1]):
                raise FloatingPointError("input_mode=hyper: the training loss is not finite (lower train.lr)")
        train_mse = float(np.mean(np.sum((self._decode(data.z_train, data.w_train) - data.x_train) ** 2, -1)))
        val_mse = float(np.mean(np.sum((self._decode(data.z_val, data.w_val) - data.x_val) ** 2, -1)))
        n_params = sum(p.numel() for p in self.model.parameters())
        return FitReport(train_mse=train_mse, val_mse=val_mse, n_params=n_params,
                         fit_seconds=time.perf_counter() - start, history={"loss": history})

    def _decode(self, z: np.ndarray, w: np.ndarray, chunk: int = 20000) -> np.ndarray:
        """x_hat of samples ``z (N, n_z)``, ``w (N, points, m)``, in physical units."""
        import torch

        s = self.scales
        out = np.empty((len(z), self.system.n))
        with torch.no_grad():
            for i in range(0, len(z), chunk):
                zz = torch.as_tensor((z[i:i + chunk] - s["z_shift"]) / s["z_scale"], dtype=torch.float32)
                ww = torch.as_tensor((w[i:i + chunk] - s["w_shift"]) / s["w_scale"], dtype=torch.float32)
                out[i:i + chunk] = self.model(zz, ww).double().numpy() * s["x_scale"] + s["x_shift"]
        return out

    def estimate(self, t: np.ndarray, y: np.ndarray, u: np.ndarray | None = None) -> np.ndarray:
        if self.model is None:
            raise RuntimeError("hyper: estimate() before fit()")
        z = self.kkl.filter(y, t=t)
        single = z.ndim == 2
        z = z[None] if single else z
        b, T, _ = z.shape
        if u is None:
            u = np.zeros((b, T, self.system.n_u))
        u = np.asarray(u, float).reshape(b, T, -1)
        traj, k = np.divmod(np.arange(b * T), T)
        h = self.kkl.hyper
        x = self._decode(z.reshape(b * T, -1), windows(u, traj, k, h.points, h.stride)).reshape(b, T, -1)
        return x[0] if single else x

    def save(self, run_dir: Path) -> None:
        import torch

        torch.save({"method": "mlp", "input_mode": "hyper", "hidden": self.hidden, "state": self.model.state_dict(),
                    "scales": {k: torch.as_tensor(v) for k, v in self.scales.items()}}, run_dir / "model.pt")

    def load(self, run_dir: Path) -> None:
        """Read back :meth:`save` with torch's safe loader (tensors only, no code)."""
        import torch

        saved = torch.load(run_dir / "model.pt", weights_only=True)
        self.model = self._build()
        self.model.load_state_dict(saved["state"])
        self.scales = {k: v.numpy() for k, v in saved["scales"].items()}

