"""Systems with inputs: the zero input changes nothing, the input families draw what they say, every
input mode runs and is read back by bench.estimate, bad keys stop at the boundary."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from bench.config.registry import get_system, options
from bench.data import inputs as I
from bench.data import simulate as S
from bench.data.datasets import DataConfig, Inputs, make_dataset, simulated_part
from bench.data.input_gain import InputGain
from bench.data.kkl import KKLConfig
from bench.pipeline.metrics import smape, smape_component
from bench.store.results import load
from tests.conftest import FAST, ROOT

INPUT_SYSTEMS = [name for name in options("system") if get_system(name).n_u > 0]
FAMILIES = sorted(set(options("input")) - {"zero"})


@pytest.mark.parametrize("name", INPUT_SYSTEMS)
def test_the_zero_input_is_the_autonomous_system_to_the_bit(name: str) -> None:
    """f(x, None) is what it was before the input existed, and f(x, 0) equals it bit for bit, on a
    single state (the solver's float path) and on a batch; so is a simulation driven by u = 0."""
    system = get_system(name)
    x = system.sample_x0(np.random.default_rng(0), 6)
    for xs in (x[0], x):
        zero = np.zeros((*xs.shape[:-1], system.n_u))
        assert np.array_equal(system.f(xs), system.f(xs, zero))
        if system.has_jacobian():
            assert np.array_equal(system.jacobian(xs), system.jacobian(xs, zero))
    t = S.time_grid(2.0, system.dt)
    off = S._integrate(system, x[:2], t)
    driven = S._integrate(system, x[:2], t, [I.Constant((0.0,) * system.n_u)] * 2)
    assert np.array_equal(off, driven)


@pytest.mark.parametrize("name", INPUT_SYSTEMS)
def test_a_constant_input_moves_the_trajectory(name: str) -> None:
    system = get_system(name)
    x0 = system.sample_x0(np.random.default_rng(1), 1)
    t = S.time_grid(2.0, system.dt)
    off = S._integrate(system, x0, t)
    on = S._integrate(system, x0, t, [I.Constant((0.5,) * system.n_u)])
    assert np.abs(on - off).max() > 1e-3


@pytest.mark.parametrize("family", FAMILIES)
def test_each_family_draws_within_its_keys_and_per_stream(family: str) -> None:
    from bench.config.registry import load_target, target_of

    cls = load_target(target_of(options("input")[family]), "input")
    cfg = cls(amplitude=0.7)
    t = np.linspace(0, 30, 3001)
    a = cfg.draw(np.random.default_rng([3, 7]), 2, 30.0).sample(t)
    b = cfg.draw(np.random.default_rng([3, 7]), 2, 30.0).sample(t)
    c = cfg.draw(np.random.default_rng([4, 7]), 2, 30.0).sample(t)
    assert a.shape == (3001, 2) and np.array_equal(a, b) and not np.array_equal(a, c)
    peak = np.abs(a).max(axis=0)
    if family == "multisine":  # the power of one sinusoid of amplitude A: rms <= A / sqrt 2
        assert np.all(np.sqrt(np.mean(a ** 2, axis=0)) <= 0.7 / np.sqrt(2) * 1.3)
    else:
        assert np.all(peak <= 0.7 + 1e-12), peak
    if family == "square":
        assert np.allclose(np.abs(a), peak)  # only +-A
    if family == "constant":
        assert np.all(a == a[0])
    if family == "steps":  # held for 1 to 5 time units: few changes
        changes = np.count_nonzero(np.diff(a[:, 0]))
        assert 30 / 5 - 1 <= changes <= 30 / 1 + 1


def test_the_chirp_sweeps_its_band() -> None:
    """The chirp's zero crossings come faster at the end of the horizon (omega_max) than at its
    start (omega_min)."""
    cfg = I.ChirpInput(amplitude=1.0, amplitude_min=1.0, omega_min=0.5, omega_max=3.0)
    t = np.linspace(0, 60, 60001)
    u = cfg.draw(np.random.default_rng(0), 1, 60.0).sample(t)[:, 0]
    crossings = np.flatnonzero(np.diff(np.sign(u)))
    first, last = np.diff(crossings[:3]).mean(), np.diff(crossings[-3:]).mean()
    assert last < first / 3  # pi / omega: from about 6 to about 1 time unit


def test_smape_is_hyperkkls_definition() -> None:
    x = np.array([[[3.0, 4.0], [0.0, 0.0]]])
    x_hat = np.array([[[0.0, 0.0], [0.0, 0.0]]])
    assert smape(x_hat - x, x_hat, x) == pytest.approx((200.0 + 0.0) / 2)
    assert smape(np.zeros((1, 1, 2)), x[:, :1], x[:, :1]) == 0.0


def test_the_per_component_smape_is_their_pipelines_definition() -> None:
    """Per component and sample, 200 |x - x_hat| / (|x| + |x_hat| + 1e-8), then the mean: by hand,
    (200 * 3 / (3 + e) + 200 * 1 / (3 + e) + 0 + 200 * 1e-3 / (1e-3 + e)) / 4, e = 1e-8, for the
    four entries below; a state
    component near zero counts near 200 where the norm-based SMAPE hardly sees it."""
    x = np.array([[[3.0, 1.0], [0.0, 1e-3]]])
    x_hat = np.array([[[0.0, 2.0], [0.0, 0.0]]])
    e = 1e-8
    by_hand = (200.0 * 3 / (3 + e) + 200.0 / (3 + e) + 0.0 + 200.0 * 1e-3 / (1e-3 + e)) / 4
    assert smape_component(x_hat, x) == pytest.approx(by_hand, rel=1e-12)
    x2, x2_hat = np.array([[[10.0, 1e-3]]]), np.array([[[10.0, 0.0]]])
    assert smape_component(x2_hat, x2) > 99.0 and smape(x2_hat - x2, x2_hat, x2) < 0.02


def test_the_test_input_leaves_the_training_data_alone() -> None:
    system = get_system("vanderpol")
    cfg = DataConfig(t_end=60.0, m=300, n_test=2, t_test=40.0).for_system(system)
    kkl = KKLConfig().filter_for(system, cfg.dt)
    a = make_dataset(system, kkl, cfg, 0.0, 0.0, 0, Inputs(I.SinusoidInput(), I.SinusoidInput()))
    b = make_dataset(system, kkl, cfg, 0.0, 0.0, 0, Inputs(I.SinusoidInput(), I.ChirpInput()))
    assert np.array_equal(a.z_train, b.z_train) and np.array_equal(a.x_train, b.x_train)
    assert not np.array_equal(a.u_test, b.u_test) and a.u_test.shape == (2, 4001, 1)
    x_train, u_train = simulated_part(system, cfg, 0, "train", Inputs(I.SinusoidInput()))
    assert u_train.shape == (*x_train.shape[:2], 1) and np.abs(u_train).max() > 0.05


def test_the_input_filter_filters_the_input_beside_y() -> None:
    """input_mode=filter: z is (z_y, z_u), z_u the output's one-output filter run on u alone."""
    system = get_system("vanderpol")
    plain = KKLConfig().filter_for(system, 0.01)
    both = KKLConfig(input_mode="filter").filter_for(system, 0.01)
    assert both.n_z == 2 * plain.n_z and both.n_u == 1
    rng = np.random.default_rng(0)
    y, u = rng.standard_normal((2, 300)), rng.standard_normal((2, 300, 1))
    z = both.filter(y, u=u)
    assert np.allclose(z[..., :plain.n_z], plain.filter(y))
    assert np.allclose(z[..., plain.n_z:], plain.filter(u[..., 0]))


def test_the_kalman_filters_use_the_input(run_cli, tmp_path: Path) -> None:
    """The EKF told the input tracks the driven Van der Pol; the same filter given u = 0 does not."""
    from bench.config.spec import resolve
    from bench.pipeline.data import dataset_for
    from tests.test_config import composed

    spec = resolve(composed("system=vanderpol", "method=ekf", "input=square", *FAST, f"results_dir={tmp_path}"))
    data = dataset_for(spec)
    observer = spec.build_observer()
    observer.fit(data)
    k = data.k_burn
    told = observer.estimate(data.t_test, data.y_test, data.u_test)
    blind = observer.estimate(data.t_test, data.y_test, np.zeros_like(data.u_test))
    err_told = np.sqrt(np.mean((told[:, k:] - data.x_test[:, k:]) ** 2))
    err_blind = np.sqrt(np.mean((blind[:, k:] - data.x_test[:, k:]) ** 2))
    assert err_told < 0.05 and err_blind > 3 * err_told


@pytest.mark.parametrize("override, message", [
    (["input=sinusoid", "system=qube"], "recordings have no input"),
    (["kkl.input_mode=filter", "system=qube"], "recordings have no input"),
    (["kkl.input_mode=affine", "system=double_pendulum"], "recordings have no input"),
    (["kkl.input_mode=hyper", "method=wm", "system=vanderpol"], "use method=mlp"),
    (["input=sinusoid", "input.amplitude_min=2", "system=vanderpol"], "input.amplitude_min: must not exceed"),
    (["input=steps", "input.hold_min=-1", "system=vanderpol"], "input.hold_min"),
    (["kkl.A_u=[[-1]]", "kkl.B_u=[1]", "system=vanderpol"], "only with kkl.input_mode=filter"),
    (["input=sinusoid", "+input.freq=2", "system=vanderpol"], "input.freq"),
    (["input=sinus", "system=vanderpol"], "input: must be one of"),
])
def test_bad_input_keys_stop_at_the_boundary(run_cli, tmp_path: Path, capsys, override: list[str],
                                             message: str) -> None:
    assert run_cli(*override, f"results_dir={tmp_path / 'res'}") != 0
    err = capsys.readouterr().err
    assert message in err, err
    assert not (tmp_path / "res" / "runs.csv").exists()


QUICK = ["system=vanderpol", "data.t_end=60", "data.m=400", "data.n_test=2", "data.t_test=40", "train.epochs=6",
         "kkl.affine_steps=60", "kkl.affine_samples=400"]


def _csv(path: Path, family: str) -> None:
    """A trajectory of the run's system under a fresh draw of ``family``, as bench.estimate reads it."""
    system = get_system("vanderpol")
    t = S.time_grid(30.0, 0.01)
    cls = {"chirp": I.ChirpInput, "sinusoid": I.SinusoidInput}[family]
    signal = cls().draw(np.random.default_rng(9), 1, 30.0)
    x = S.simulate(system, np.array([[1.0, -0.5]]), t, [signal])[0]
    pd.DataFrame({"time": t, "y": system.h(x), "u": signal.sample(t)[:, 0], "x1": x[:, 0],
                  "x2": x[:, 1]}).to_csv(path, index=False)


@pytest.mark.parametrize("mode", ["ignore", "filter", "affine", "hyper"])
def test_every_input_mode_runs_and_is_read_back_by_estimate(run_cli, tmp_path: Path, capsys, mode: str) -> None:
    from bench.commands.estimate import main as estimate_main

    res = tmp_path / "res"
    assert run_cli(*QUICK, "method=mlp", "input=sinusoid", "test_input=chirp", f"kkl.input_mode={mode}",
                   f"results_dir={res}") == 0
    row = load(res).iloc[-1]
    assert row.status == "ok" and row["input"] == "sinusoid" and row["test_input"] == "chirp"
    assert row["kkl.input_mode"] == mode and 0 <= row.test_smape <= 200
    assert (pd.isna(row.lip_sdp)) == (mode == "hyper")  # hyper's decoder has no fixed weights to certify
    run_dir = Path(row.run_dir)
    if mode == "affine":
        assert (run_dir / "input_gain.npz").exists()
    path = tmp_path / "rec.csv"
    _csv(path, "chirp")
    capsys.readouterr()
    assert estimate_main([str(run_dir), str(path), "--out", str(tmp_path / "est.csv")]) == 0
    out = capsys.readouterr().out
    assert "test_rmse=" in out
    pd.read_csv(path).drop(columns=["u"]).to_csv(tmp_path / "no_u.csv", index=False)
    assert estimate_main([str(run_dir), str(tmp_path / "no_u.csv")]) == 2
    assert "no 'u' column" in capsys.readouterr().err


def test_a_corrupted_input_gain_is_refused(run_cli, tmp_path: Path, capsys) -> None:
    from bench.commands.estimate import main as estimate_main

    res = tmp_path / "res"
    assert run_cli(*QUICK, "method=mlp", "input=sinusoid", "kkl.input_mode=affine", f"results_dir={res}") == 0
    run_dir = Path(load(res).iloc[-1].run_dir)
    with np.load(run_dir / "input_gain.npz") as f:
        arrays = dict(f)
    arrays["W0"] = arrays["W0"][:, :-1]  # a layer that no longer takes n_z inputs
    np.savez(run_dir / "input_gain.npz", **arrays)
    path = tmp_path / "rec.csv"
    _csv(path, "sinusoid")
    assert estimate_main([str(run_dir), str(path)]) == 2
    assert "input_gain.npz" in capsys.readouterr().err
    with pytest.raises(ValueError):
        InputGain.from_arrays({**arrays, "m": np.array(2)}, 5, 1)


@pytest.mark.slow
def test_a_users_system_with_an_input_runs_every_mode_from_its_own_folder(tmp_path: Path) -> None:
    folder = tmp_path / "mine"
    shutil.copytree(ROOT / "examples", folder, ignore=shutil.ignore_patterns("__pycache__", "tutorial*"))
    env = {**os.environ, "PYTHONPATH": str(folder)}
    for i, mode in enumerate(["ignore", "filter", "affine", "hyper"]):
        for method in (["mlp", "ekf"] if mode == "ignore" else ["mlp"]):
            cmd = [sys.executable, "-m", "bench.run", f"hydra.searchpath=[file://{folder / 'conf'}]",
                   "system=forced_pendulum", f"method={method}", "input=multisine", f"kkl.input_mode={mode}",
                   *QUICK[1:], f"results_dir={tmp_path / 'res'}", f"hydra.run.dir={tmp_path / f'run{i}{method}'}"]
            done = subprocess.run(cmd, cwd=tmp_path, env=env, capture_output=True, text=True, timeout=600)
            assert done.returncode == 0, done.stderr[-2000:]
    table = load(tmp_path / "res")
    assert set(table["kkl.input_mode"]) == {"ignore", "filter", "affine", "hyper"}
    assert (table.status == "ok").all() and set(table.system) == {"forced_pendulum"}


@pytest.mark.slow
def test_the_affine_observer_tracks_the_immersion_of_a_linear_oscillator() -> None:
    """x1' = x2, x2' = -x1 + u, y = x1: T is linear (A T - T F = -B H, a Sylvester equation) and
    Psi = T G is constant, so z = T(x) is known along every trajectory. Under a multisine the
    learned input-affine observer stays far closer to T(x) than the linear filter, which ignores u
    (with ``kkl.affine_noise=0`` it does not: Psi is then unconstrained just off the set T(X))."""
    from dataclasses import dataclass
    from typing import ClassVar

    from scipy.linalg import solve_sylvester

    from systems.base import System, assemble, components, input_components

    @dataclass(frozen=True)
    class Oscillator(System):
        name: str = "oscillator"
        n: int = 2
        t_end: float = 60.0
        burn_in: float = 10.0
        x0_low: tuple[float, ...] = (-1.0, -1.0)
        x0_high: tuple[float, ...] = (1.0, 1.0)
        kkl_A: tuple[tuple[float, ...], ...] = tuple(
            tuple(-float(k) if i == j else 0.0 for j in range(5)) for i, k in enumerate(range(1, 6)))
        kkl_B: tuple[float, ...] = (1.0,) * 5
        n_train: int = 6
        inputs: ClassVar[tuple[str, ...]] = ("u",)

        def f(self, x: np.ndarray, u: np.ndarray | None = None) -> np.ndarray:
            x1, x2 = components(x)
            return assemble([x2, -x1 if u is None else -x1 + input_components(u, x, 1)[0]], x)

        def h(self, x: np.ndarray) -> np.ndarray:
            return x[..., 0]

    system = Oscillator()
    cfg = DataConfig(m=2000).for_system(system)
    kkl = KKLConfig(input_mode="affine").filter_for(system, cfg.dt)
    T = solve_sylvester(kkl.A, -np.array([[0.0, 1.0], [-1.0, 0.0]]), -kkl.B[:, None] @ np.array([[1.0, 0.0]]))
    inputs = Inputs(I.MultisineInput(), I.MultisineInput())
    data = make_dataset(system, kkl, cfg, 0.0, 0.0, 0, inputs)
    x, u = simulated_part(system, cfg, 0, "test", inputs)
    k = int(round(cfg.burn_in / cfg.dt))
    Tx = x[:, k:] @ T.T
    y = system.h(x)
    gap = {name: np.linalg.norm(z[:, k:] - Tx) / np.linalg.norm(Tx)
           for name, z in (("linear", kkl.filter(y)), ("affine", data.kkl.filter(y, u=u)))}
    assert gap["affine"] < gap["linear"] / 3, gap


def test_a_learned_input_gain_is_read_back_only_when_sealed(tmp_path: Path) -> None:
    """Psi is kept in the cache and read back equal; an entry whose bytes changed, or one of
    another filter's shape, is not used."""
    from bench.data.input_gain import GainSettings, learn_input_gain, read_gain, write_gain

    rng = np.random.default_rng(0)
    args = [rng.standard_normal(s) for s in ((50, 2), (50, 5), (50, 2), (50, 2), (50, 1), (50, 1))]
    gain = learn_input_gain(*args, -np.diag(np.arange(1.0, 6.0)), np.ones(5), GainSettings(steps=3, samples=50), 0)
    write_gain(tmp_path, "k", gain)
    back = read_gain(tmp_path, "k", 5, 1)
    assert back is not None and all(np.array_equal(a, b) for a, b in zip(back.arrays().values(), gain.arrays().values()))
    assert read_gain(tmp_path, "other", 5, 1) is None  # another key: not this entry
    assert read_gain(tmp_path, "k", 4, 1) is None  # not a gain of a filter with n_z = 4
    path = tmp_path / "gain-k.npz"
    with np.load(path) as f:
        arrays = dict(f)
    arrays["W0"] = arrays["W0"] + 1e-9
    np.savez(path, **arrays)
    assert read_gain(tmp_path, "k", 5, 1) is None  # tampered: its seal no longer holds


def test_input_gains_learned_in_one_stack_equal_each_learned_alone() -> None:
    """learn_input_gains: each member of a stack (its own data, seed and filter) gets the gain
    it gets alone, to round-off; a member whose training diverges is an error in its place
    and leaves the others as they are; problems of other shapes are refused."""
    from bench.data.input_gain import GainProblem, GainSettings, learn_input_gains

    def problem(seed: int, scale: float = 1.0) -> GainProblem:
        rng = np.random.default_rng(seed)
        arrays = [rng.standard_normal(s) for s in ((60, 2), (60, 5), (60, 2), (60, 2), (60, 1), (60, 2))]
        arrays[3] = arrays[3] * scale
        return GainProblem(*arrays, -np.diag(np.arange(1.0, 6.0)) * (1 + seed), np.ones(5), seed)

    settings = GainSettings(steps=20, samples=60)
    problems = [problem(0), problem(1), problem(2, scale=1e300)]  # the last one's residual overflows
    together = learn_input_gains(problems, settings)
    for p, gain in zip(problems[:2], together[:2], strict=True):
        alone = learn_input_gains([p], settings)[0]
        assert not isinstance(gain, Exception) and not isinstance(alone, Exception)
        for a, b in zip(gain.arrays().values(), alone.arrays().values(), strict=True):
            np.testing.assert_allclose(a, b, rtol=1e-10, atol=1e-12)
    assert isinstance(together[2], FloatingPointError)
    assert gain.weights[-1][0].shape == (5 * 2, 32)  # Psi(z) is (n_z, m) = (5, 2)
    other = GainProblem(*[a[:30] for a in list(vars(problems[0]).values())[:6]], problems[0].A, problems[0].B, 0)
    with pytest.raises(ValueError, match="share their shapes"):
        learn_input_gains([problems[0], other], settings)


@pytest.mark.parametrize("split", ["blocks", "trajectories", "instants"])
def test_the_input_gain_is_fitted_on_the_training_side_of_the_split_only(split: str) -> None:
    """The samples Psi and T_phi are fitted to never include a validation sample's instant (nor,
    under blocks or trajectories, any instant of a held-out block or trajectory), and a data set's
    split is the one its network trains and validates on."""
    from bench.data.datasets import gain_problem, held_out, sample_split

    system = get_system("vanderpol")
    cfg = DataConfig(t_end=30.0, m=300, n_train=3, val_split=split).for_system(system)
    kkl = KKLConfig(input_mode="affine", affine_samples=10_000).filter_for(system, cfg.dt)
    inputs = Inputs(I.MultisineInput(), I.MultisineInput())
    x, u = simulated_part(system, cfg, 0, "train", inputs)
    k = int(round(cfg.burn_in / cfg.dt))
    units = [[x.shape[1] - k]] * x.shape[0]
    train, val, _ = sample_split(cfg, 0, units)
    held = held_out(cfg, units, val)
    assert held[val].all() and not held[train].any()
    problem = gain_problem(system, kkl, cfg, 0, x, system.h(x), u, held.reshape(x.shape[0], -1))
    x_s = x[:, k:].reshape(-1, system.n)
    forbidden = {tuple(r) for r in x_s[held]}
    allowed = {tuple(r) for r in x_s[~held]}
    used = {tuple(r) for r in problem.x}
    assert used and used <= allowed and not used & forbidden
    assert len(problem.x) == min(10_000, int((~held.reshape(x.shape[0], -1)[:, :-1]).sum()))
    data = make_dataset(system, kkl, cfg, 0.0, 0.0, 0, inputs)
    assert {tuple(r) for r in data.x_val} <= {tuple(r) for r in x_s[val]}  # the split the gain avoided


@pytest.mark.parametrize("family", [I.ConstantInput(), I.SinusoidInput(), I.SquareInput(), I.MultisineInput(),
                                    I.StepsInput(), I.ChirpInput()], ids=lambda f: f.name)
def test_a_signal_sampled_on_a_grid_is_its_value_at_every_time(family: I.InputConfig) -> None:
    """The vectorized ``sample`` of each family gives the same numbers as ``value`` point by point
    (what the solver sees), the square wave's signs and the steps' switching times included."""
    rng = np.random.default_rng(3)
    t = np.linspace(0.0, 40.0, 4001)
    for m in (1, 2):
        for _ in range(3):
            signal = family.draw(rng, m, 40.0)
            grid = signal.sample(t)
            assert grid.shape == (len(t), m)
            assert np.array_equal(grid, np.array([signal.value(float(tk)) for tk in t]))


@pytest.mark.parametrize("m", [1, 2])
def test_the_affine_filter_s_input_term_is_gd_psi_u(m: int) -> None:
    """``InputGain.driven(G)`` (standardization and, for one input, G folded into the layers)
    is G Psi(z) u to round-off."""
    rng = np.random.default_rng(0)
    n_z = 4
    layers = ((rng.normal(size=(8, n_z)), rng.normal(size=8)), (rng.normal(size=(n_z * m, 8)), rng.normal(size=n_z * m)))
    gain = InputGain(layers, rng.normal(size=n_z), rng.uniform(0.5, 2.0, n_z), m)
    G = rng.normal(size=(n_z, n_z))
    z, u = rng.normal(size=(6, n_z)), rng.normal(size=(6, m))
    direct = np.einsum("bij,bj->bi", gain(z), u) @ G.T
    assert np.allclose(gain.driven(G)(z, u), direct, rtol=1e-12, atol=1e-12)
    assert not np.allclose(gain.driven(2 * G)(z, u), direct)
