"""The Observer interface every method obeys, and the shared machinery of the neural KKL methods.

An observer is fitted on a :class:`bench.data.datasets.Dataset` and then estimates a state sequence from a
measured output sequence: ``estimate(t, y) -> x_hat`` with ``y (batch, T)`` (``(batch, T, p)``
for p outputs), the time stamps ``t (T,)`` or ``(batch, T)`` (the grid of step dt, or a
recording's own, not uniform) and ``x_hat (batch, T, n)``; a system's inputs come as ``u (batch,
T, m)`` (``estimate(t, y, u)``; an observer that takes no ``u`` serves the autonomous systems).
KKL methods filter y (and, with ``kkl.input_mode=filter``, u) to z with the configured filter
(started at z = 0) and apply their learned map x_hat = T_dagger(z); model-based methods use the
system's model.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any, ClassVar

import numpy as np

from bench.data.datasets import STREAM_BATCHES, STREAM_INIT, Dataset, stream
from bench.data.kkl import KKLFilter
from bench.records import ConfigError, Record, setting
from bench.stages import stage
from bench.training.config import TrainConfig
from systems.base import System

if TYPE_CHECKING:
    import torch

    from bench.training.train import StackModel

# torch, the training (bench.training.train) and the networks (bench.training.relu_net) are imported where they
# are used: the records here are what a run's config is checked with, before torch is imported.


@dataclass
class FitReport:
    """What fitting produced: the paper's losses on the training / validation samples (empty for
    methods that are not trained on samples), the trainable parameter count, and the fit time."""

    train_mse: float | None = None
    val_mse: float | None = None
    n_params: int | None = None
    fit_seconds: float = 0.0
    history: dict[str, list[float]] = field(default_factory=dict)
    error: str | None = None  # a member of a stack whose training failed: why


@dataclass(frozen=True)
class MapCertificate:
    """A certified Lipschitz constant of an observer's own map z -> x_hat that is not a ReLU
    network (which LipSDP certifies): ``upper`` (proven, in the row's ``column``), ``lower`` (the
    largest sampled Jacobian norm: ``lip_lower``) and ``offset`` = ||x_hat(0)||, so that
    Theorem 1's bound and the held-out bound apply to it as to a network."""

    column: str
    upper: float
    lower: float
    offset: float


@dataclass(frozen=True)
class BuildContext:
    """What a method's record needs besides its own keys to build the run's observer."""

    system: System
    kkl: KKLFilter
    seed: int
    train: TrainConfig
    test_noise: float
    noise: float = 0.0  # the training data's


@dataclass(frozen=True, kw_only=True)
class MethodConfig(Record):
    """A method's config record: its fields are the ``method.*`` keys with their defaults, and
    :meth:`build` is its factory. ``conf/method/NAME.yaml`` names it by ``_target_``.

    ``name`` is the method's name in the table; ``trains`` says whether the ``train.*`` keys
    apply (and so belong to the run's identity and row); ``stacks`` whether a batched sweep
    trains its networks in stacks (``fit_together``); ``lockstep`` whether a sweep's observers of
    it estimate together (:meth:`Observer.estimate_together`); ``validates_on_trajectory``
    whether it is scored on a validation trajectory of its own (it has no validation samples)."""

    name: ClassVar[str] = ""
    trains: ClassVar[bool] = False
    stacks: ClassVar[bool] = False
    lockstep: ClassVar[bool] = False
    validates_on_trajectory: ClassVar[bool] = False

    def build(self, ctx: BuildContext) -> Observer:  # pragma: no cover - interface
        raise NotImplementedError

    @property
    def learns_from_trajectories(self) -> bool:
        """Whether the method learns from every state of the training trajectories (a model
        identified from them), so that a label budget (``data.labels``) does not apply; default:
        it learns from samples."""
        return False

    def check_system(self, system: System, key: str) -> None:
        """Checks against the run's system (a :class:`ConfigError` naming the key); default: none."""

    def for_run(self, system: System, test_noise: float, noise: float = 0.0) -> MethodConfig:
        """The record with the keys left to the run filled in (the Kalman filters' tuned q), given
        the run's test and training noise levels; default: itself."""
        return self


@dataclass(frozen=True, kw_only=True)
class NeuralMethodConfig(MethodConfig):
    """The record of a KKL method whose T_dagger is a ReLU network trained on (z_i, x_i)."""

    trains: ClassVar[bool] = True
    stacks: ClassVar[bool] = True
    hidden: list[int] = setting([8, 8], ge=1, doc="hidden widths")
    scale_states: bool = setting(False, doc="train on the states standardized by the training samples' "
                                 "mean and standard deviation (per state; the saved network maps back to "
                                 "physical units, and a prior bound gamma holds for the standardized map)")
    scale_inputs: bool = setting(False, doc="feed the network z standardized by the training samples' mean and "
                                 "standard deviation (per filter state; folded into the saved first layer, "
                                 "and a prior bound gamma holds for the standardized map)")

    def check(self, key: str) -> None:
        if not self.hidden:
            raise ConfigError(f"{key}.hidden: must be a non-empty list of widths, got []")


class Observer(ABC):
    """fit on a data set, then estimate states from outputs on the time grid."""

    name: ClassVar[str]
    # The cost per step and trajectory of the last estimate when it was computed ahead, with other
    # runs' (the Kalman filters' lockstep); None: the estimate call itself is timed.
    ahead_seconds_per_step: float | None = None
    # How a trained observer is kept between runs (``bench.pipeline.fitcache.FIT_CACHES``):
    # "network" (a ReLU network's weights), "hyper" (HyperKKL's decoder), or None (not kept).
    fit_cache: ClassVar[str | None] = None

    def __init__(self, system: System, kkl: KKLFilter, seed: int) -> None:
        self.system, self.kkl, self.seed = system, kkl, int(seed)

    @abstractmethod
    def fit(self, data: Dataset) -> FitReport: ...

    @abstractmethod
    def estimate(self, t: np.ndarray, y: np.ndarray, u: np.ndarray | None = None) -> np.ndarray: ...

    def save(self, run_dir: Path) -> None:
        """Write the trained model into the run directory (default: ``weights.npz`` if the
        observer has ``weights``, a plain ReLU network)."""
        if getattr(self, "weights", None) is not None:
            from bench.training.relu_net import save_weights

            save_weights(run_dir / "weights.npz", self.weights)

    def use_filter(self, kkl: KKLFilter) -> None:
        """Take the data set's KKL filter (``kkl.input_mode=affine``: with its learned Psi) as the
        one to estimate with (an observer that reads no filter state ignores it)."""
        self.kkl = kkl

    def lockstep_key(self) -> tuple | None:
        """What observers must share to estimate in one lockstep (:meth:`estimate_together`), or
        None (the default) for one that estimates alone."""
        return None

    @classmethod
    def estimate_together(cls, calls: list[tuple]) -> list[np.ndarray]:
        """Several observers' estimates (``(observer, t, y, u)`` each, all with one
        :meth:`lockstep_key`) in one lockstep; only for observers with a lockstep key."""
        raise NotImplementedError(f"{cls.__name__} estimates alone")

    def lipsdp_log_multipliers(self) -> list[np.ndarray] | None:
        """The logarithms of multipliers T_l (one vector per hidden layer) that the trained
        network's own structure proves feasible for the LipSDP-Neuron LMI at rho = gamma^2, for
        ``bench.certificates.lipsdp`` to verify as one more candidate beside the SDP's (logarithms, so that
        badly scaled layers do not overflow them); None (the default) where there are none."""
        return None

    def map_certificate(self, data: Dataset) -> MapCertificate | None:
        """The certificate of a learned map that is not a ReLU network (:class:`MapCertificate`),
        checked against its sampled lower bound on the training samples; None (the default):
        a ReLU network (certified by LipSDP) or no learned map."""
        return None

    def health_note(self) -> str:
        """A note on the observer's own state after the last :meth:`estimate` ("" for none, the
        default; a Kalman filter's covariance that blew up), kept in metrics.json. It flags
        nothing: whether a run diverged is one rule for every observer
        (:func:`bench.pipeline.metrics.divergence`)."""
        return ""

    def load(self, run_dir: Path) -> None:
        """Read back what :meth:`save` wrote (``python -m bench.estimate``); default: the
        ``weights.npz`` of a network."""
        path = run_dir / "weights.npz"
        if not path.exists():
            raise FileNotFoundError(f"{run_dir}: no weights.npz for {self.name or type(self).__name__}")
        from bench.training.relu_net import load_weights

        self.weights = load_weights(path)


class NeuralKKLObserver(Observer):
    """A KKL observer whose inverse map T_dagger is a ReLU network trained on (z_i, x_i).

    Subclasses build the stacked torch model (:meth:`build_stack`) and may add a regularizer.
    """

    fit_cache: ClassVar[str | None] = "network"

    def __init__(
        self, system: System, kkl: KKLFilter, seed: int, hidden: list[int], train: TrainConfig
    ) -> None:
        super().__init__(system, kkl, seed)
        self.hidden = [int(h) for h in hidden]
        self.train_cfg = train
        self.weights: list[tuple[np.ndarray, np.ndarray]] | None = None
        self.state: dict[str, torch.Tensor] = {}
        self.scale_states = False  # method.scale_states (set by the run's spec)
        self.scale_inputs = False  # method.scale_inputs (likewise)

    # --- what a subclass provides -------------------------------------------------------------
    @classmethod
    @abstractmethod
    def build_stack(cls, members: list[NeuralKKLObserver]) -> StackModel: ...

    @abstractmethod
    def init_member(self, stack: StackModel, k: int, gen: torch.Generator, out_bias: torch.Tensor) -> None: ...

    @classmethod
    def regularizer(cls, members: list[NeuralKKLObserver]):  # noqa: ANN206 - callable or None
        return None

    def hyper(self) -> dict[str, Any]:
        """The method's own settings (for metrics.json)."""
        return {"hidden": self.hidden}

    # --- shared -------------------------------------------------------------------------------
    def init_generator(self) -> torch.Generator:
        import torch

        return torch.Generator().manual_seed(int(stream(self.seed, STREAM_INIT).integers(2**62)))

    def batch_seed(self) -> int:
        return int(stream(self.seed, STREAM_BATCHES).integers(2**62))

    def fit(self, data: Dataset) -> FitReport:
        return fit_together([self], [data], progress=True)[0]

    def estimate(self, t: np.ndarray, y: np.ndarray, u: np.ndarray | None = None) -> np.ndarray:
        if self.weights is None:
            raise RuntimeError(f"{self.name}: estimate() before fit()")
        from bench.training.relu_net import numpy_forward

        return numpy_forward(self.kkl.filter(y, t=t, u=u), self.weights)

    def save(self, run_dir: Path) -> None:
        import torch

        from bench.training.relu_net import save_weights

        assert self.weights is not None
        save_weights(run_dir / "weights.npz", self.weights)
        if self.kkl.gain is not None:  # kkl.input_mode=affine: the observer's learned Psi
            np.savez(run_dir / "input_gain.npz", **self.kkl.gain.arrays())
        torch.save({"method": self.name, "hyper": self.hyper(), "direct": self.state},
                   run_dir / "model.pt")


    def load(self, run_dir: Path) -> None:
        """The network's ``weights.npz`` and, for ``kkl.input_mode=affine``, its ``input_gain.npz``
        (checked against the filter: shapes, dtype, finite values)."""
        super().load(run_dir)
        if self.kkl.mode == "affine":
            from bench.data.input_gain import InputGain

            with np.load(run_dir / "input_gain.npz", allow_pickle=False) as f:
                gain = InputGain.from_arrays(dict(f), self.kkl.n_zy, self.system.n_u)
            self.kkl = self.kkl.with_gain(gain)


class BoundedKKLObserver(NeuralKKLObserver):
    """A neural KKL observer whose network has a prior Lipschitz bound ``gamma`` by construction
    (wm, sn, orth, aol)."""

    def __init__(self, system: System, kkl: KKLFilter, seed: int, hidden: list[int],
                 train: TrainConfig, gamma: float) -> None:
        super().__init__(system, kkl, seed, hidden, train)
        self.gamma = float(gamma)

    @staticmethod
    def gammas(members: list[NeuralKKLObserver]) -> torch.Tensor:
        """Every member's bound, ``(K,)`` float64, for the stack."""
        import torch

        return torch.tensor([m.gamma for m in members], dtype=torch.float64)  # type: ignore[attr-defined]

    def hyper(self) -> dict[str, Any]:
        return {"hidden": self.hidden, "gamma": self.gamma}


def _member_state(stack: StackModel, k: int) -> dict[str, torch.Tensor]:
    out = {name: t[k].detach().clone() for name, t in stack.state_dict().items()}
    return out


def fit_together(
    members: list[NeuralKKLObserver], datasets: list[Dataset], progress: bool = True, desc: str = "train"
) -> list[FitReport]:
    """Train several observers of one class and architecture as one stack (the batched
    training; a single run is a stack of one). Each member keeps its own data, initialization
    and minibatch order."""
    import torch

    from bench.training.relu_net import Weights, numpy_forward
    from bench.training.train import train_stack

    cls = type(members[0])
    if any(type(m) is not cls or m.hidden != members[0].hidden for m in members):
        raise ValueError("fit_together: members must share one method and architecture")
    if len({d.z_train.shape for d in datasets}) != 1:
        raise ValueError("fit_together: members' training sets must have one shape")
    if len({(m.scale_states, m.scale_inputs) for m in members}) != 1:
        raise ValueError("fit_together: members must share method.scale_states and method.scale_inputs")
    stack = cls.build_stack(members)
    f64 = torch.float64
    z_tr = torch.as_tensor(np.stack([d.z_train for d in datasets]), dtype=f64)
    x_tr = torch.as_tensor(np.stack([d.x_train for d in datasets]), dtype=f64)
    z_va = torch.as_tensor(np.stack([d.z_val for d in datasets]), dtype=f64)
    x_va = torch.as_tensor(np.stack([d.x_val for d in datasets]), dtype=f64)
    scaled = members[0].scale_states
    if scaled:  # method.scale_states: each member learns (x - mean) / std of its own training samples
        shift = x_tr.mean(1, keepdim=True)
        spread = x_tr.std(1, keepdim=True)
        spread = torch.where(spread > 0, spread, torch.ones_like(spread))  # a constant state stays as it is
        x_tr, x_va = (x_tr - shift) / spread, (x_va - shift) / spread
    scaled_in = members[0].scale_inputs
    if scaled_in:  # method.scale_inputs: each member sees (z - mean) / std of its own training samples
        # (the filter states of a slow output with a large offset, e.g. a pendulum's angle near pi,
        # differ by a few percent of their mean: unscaled, a ReLU network's first layer sees
        # nearly collinear inputs)
        z_shift = z_tr.mean(1, keepdim=True)
        z_spread = z_tr.std(1, keepdim=True)
        z_spread = torch.where(z_spread > 0, z_spread, torch.ones_like(z_spread))
        z_tr, z_va = (z_tr - z_shift) / z_spread, (z_va - z_shift) / z_spread
    for k, (member, d) in enumerate(zip(members, datasets, strict=False)):
        out_bias = torch.zeros(d.x_train.shape[1], dtype=f64) if scaled else torch.as_tensor(d.x_train.mean(0))
        member.init_member(stack, k, member.init_generator(), out_bias)
    with stage("training"):
        result = train_stack(
            stack, z_tr, x_tr, z_va, x_va, members[0].train_cfg,
            batch_seeds=[m.batch_seed() for m in members],
            regularizer=cls.regularizer(members), progress=progress, desc=desc,
        )
    with torch.no_grad():
        weights: Weights = stack.explicit()
    K = len(members)
    n_params = sum(p.numel() for p in stack.parameters()) // K
    reports = []
    for k, (member, d) in enumerate(zip(members, datasets, strict=True)):
        member.weights = [(W[k].detach().numpy().copy(), b[k].detach().numpy().copy()) for W, b in weights]
        member.state = _member_state(stack, k)
        train_mse, val_mse = float(result.train_mse[k]), float(result.val_mse[k])
        if scaled_in:  # folded into the first layer: W1 ((z - mean) / std) + b1 = W1' z + b1'
            s_in, mu_in = z_spread[k, 0].numpy(), z_shift[k, 0].numpy()
            W_in, b_in = member.weights[0]
            W_phys = W_in / s_in[None, :]
            member.weights[0] = (W_phys, b_in - W_phys @ mu_in)
            member.state["in_scale"], member.state["in_shift"] = z_spread[k, 0].clone(), z_shift[k, 0].clone()
        if scaled:
            # Back to physical units, folded into the output layer: x = std * f(z) + mean.
            s, mu = spread[k, 0].numpy(), shift[k, 0].numpy()
            W_out, b_out = member.weights[-1]
            member.weights[-1] = (s[:, None] * W_out, s * b_out + mu)
            member.state["out_scale"], member.state["out_shift"] = spread[k, 0].clone(), shift[k, 0].clone()
        if scaled or scaled_in:  # the losses reported are the physical ones, as for every other network
            train_mse, val_mse = (float(np.mean(np.sum((numpy_forward(zz, member.weights) - xx) ** 2, -1)))
                                  for zz, xx in ((d.z_train, d.x_train), (d.z_val, d.x_val)))
        reports.append(FitReport(
            train_mse=train_mse, val_mse=val_mse,
            n_params=n_params, fit_seconds=result.seconds / K, history=result.history[k],
            error=result.failed[k] if result.failed else None,
        ))
    return reports
