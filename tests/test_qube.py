"""The recorded QUBE-Servo 2: its shipped recordings, its model, the filter on recorded time
stamps, every method on it, and ``bench.pipeline.estimate`` on a test recording."""

from __future__ import annotations

import gzip
import hashlib
import subprocess
import sys

import numpy as np
import pandas as pd
import pytest
from hydra import compose, initialize_config_dir
from scipy.integrate import odeint

from bench.commands.estimate import main as estimate_main
from bench.config.registry import CONF_DIR
from bench.config.spec import resolve
from bench.data.kkl import KKLFilter
from bench.pipeline.data import dataset_for
from bench.store.results import load
from systems.checks import jacobian_error
from systems.qube import COLUMNS, RECORDINGS, Qube
from tests.conftest import ROOT

# Short: few samples and epochs; one test recording.
QUICK = ["system=qube", "data.m=600", "train.epochs=3", "data.test_files=[8]"]


def test_the_recordings_are_the_originals_with_the_documented_columns() -> None:
    sums = dict(line.split()[::-1] for line in (RECORDINGS / "SHA256SUMS").read_text().splitlines())
    assert len(sums) == 10 and (RECORDINGS / "LICENSE.md").read_text().startswith("MIT License")
    system = Qube()
    for i in system.recording_numbers():
        raw = gzip.open(RECORDINGS / f"example_csv_fin{i}.csv.gz").read()
        assert hashlib.sha256(raw).hexdigest() == sums[f"example_csv_fin{i}.csv"]
        df = pd.read_csv(RECORDINGS / f"example_csv_fin{i}.csv.gz")
        assert tuple(df.columns) == COLUMNS and len(df) > 2500
        t, x = system.load_recording(i)
        steps = np.diff(t)
        assert t[0] == 0 and 11 < t[-1] < 14 and steps.min() > 0.003 and steps.max() < 0.005
        assert np.std(steps) > 0  # not uniform: the filter must use the stamps
        # alpha from the hanging position is continuous (no jump of 2 pi) on every recording
        assert np.abs(np.diff(x[:, 1])).max() < 0.5 and np.abs(x[:, 1]).max() < 2.7


def test_the_model_follows_the_recordings_in_their_sign_convention() -> None:
    """From a recording's first state the model tracks alpha and theta over 2 s; flipping the
    sign of alpha makes theta's error several times larger (SOURCE: 0.10-0.35 rad in alpha)."""
    system = Qube()
    assert jacobian_error(system) < 1e-6
    for i in (1, 2, 3):
        t, x = system.load_recording(i)
        k = np.searchsorted(t, 2.0)
        sim = odeint(lambda s, _: system.f(s), x[0], t[:k], rtol=1e-10, atol=1e-10)
        err = np.sqrt(np.mean(system.state_error(sim, x[:k]) ** 2, axis=0))
        flipped = x[0] * np.array([1, -1, 1, -1])
        sim_f = odeint(lambda s, _: system.f(s), flipped, t[:k], rtol=1e-10, atol=1e-10)
        err_f = np.sqrt(np.mean(system.state_error(sim_f * np.array([1, -1, 1, -1]), x[:k]) ** 2, axis=0))
        assert err[1] < 0.4 and err[0] < 0.35 and err_f[0] > 3 * err[0], (i, err, err_f)


@pytest.mark.parametrize("A", [np.diag([-5.0, -10.0, -20.0]), np.array([[-1.0, 2.0, 0], [-2.0, -1.0, 0], [0, 1.0, -3.0]])])
def test_the_filter_on_recorded_steps(A) -> None:
    B = np.array([1.0, 2.0, 3.0])
    kkl = KKLFilter.from_config(A, B, 0.004)
    rng = np.random.default_rng(0)
    y = rng.standard_normal((2, 300))
    uniform = kkl.filter(y)
    steps = np.full((2, 299), 0.004)
    np.testing.assert_allclose(kkl._filter_steps(y[..., None], None, steps), uniform, rtol=1e-12, atol=1e-14)
    # Non-uniform: one step of h equals two steps of h / 2 holding the same sample (exact hold).
    t = np.concatenate([[0.0], np.cumsum(rng.uniform(0.003, 0.005, 299))])
    z = kkl.filter(y, t=t)
    t2 = np.sort(np.concatenate([t, 0.5 * (t[1:] + t[:-1])]))
    z2 = kkl.filter(np.repeat(y, 2, axis=1)[:, :-1], t=t2)
    np.testing.assert_allclose(z2[:, ::2], z, rtol=1e-10, atol=1e-12)


def _run(tmp_path, *args: str) -> subprocess.CompletedProcess:
    flags = [a for a in args if a == "-m"]  # Hydra's flags come before the overrides
    args = tuple(a for a in args if a != "-m")
    return subprocess.run([sys.executable, "-m", "bench.run", *flags, *QUICK, *args, f"results_dir={tmp_path}",
                           f"hydra.run.dir={tmp_path}/h", f"hydra.sweep.dir={tmp_path}/s"],
                          cwd=ROOT, capture_output=True, text=True, timeout=600)


@pytest.mark.slow
def test_every_method_runs_on_the_recordings(tmp_path) -> None:
    res = _run(tmp_path, "-m", "hydra/launcher=batched", "method=wm,mlp,pon,sn,orth,aol,ekf,ukf")
    assert res.returncode == 0, res.stderr[-2000:]
    df = load(tmp_path)
    assert sorted(df.method) == ["aol", "ekf", "mlp", "orth", "pon", "sn", "ukf", "wm"] and (df.status == "ok").all()
    for name in ("theta", "alpha", "theta_dot", "alpha_dot"):
        assert df[f"rmse_{name}"].notna().all() and df[f"trivial_rmse_{name}"].notna().all()
    assert (df["data.train_on"] == "recordings").all() and (df["system.output"] == "theta").all()
    nets = df[df.method.isin(["wm", "mlp", "pon", "sn", "orth", "aol"])]
    assert (nets.hidden == "32-32").all()  # the system's own default
    assert (df.rmse_theta < df.trivial_rmse_theta).all()
    assert (nets.lip_lower <= nets.lip_sdp).all()
    # Standardized states (the system's default): gamma bounds the map onto the standardized
    # states, so the saved network's certified constant is at most gamma times the largest spread.
    assert nets["method.scale_states"].all()
    with initialize_config_dir(config_dir=str(CONF_DIR), version_base="1.3"):
        spec = resolve(compose(config_name="config", overrides=[*QUICK, f"results_dir={tmp_path}"]))
    c = float(dataset_for(spec).x_train.std(0, ddof=1).max())
    bounded = nets[nets.gamma.notna()]
    assert len(bounded) == 4 and (bounded.lip_sdp <= c * bounded.gamma * (1 + 1e-6)).all()


@pytest.mark.slow
def test_other_outputs_and_training_on_the_model(tmp_path) -> None:
    res = _run(tmp_path, "-m", "method=mlp,ekf", "system.output=both,alpha")
    assert res.returncode == 0, res.stderr[-2000:]
    res = _run(tmp_path, "method=mlp", "data.train_on=model", "data.n_train=2", "data.t_end=4")
    assert res.returncode == 0, res.stderr[-2000:]
    df = load(tmp_path)
    assert (df.status == "ok").all() and len(df) == 5
    both = df[df["system.output"] == "both"]
    assert (both.n_z == 18).all() and (both.rmse_alpha < both.trivial_rmse_alpha).all()
    # measured, alpha is what the EKF tracks best (its R is the encoders' quantization)
    assert (both[both.method == "ekf"].rmse_alpha < 0.01).all()
    assert (df[df["data.train_on"] == "model"]["data.n_train"] == 2).all()


@pytest.mark.parametrize("args, message", [
    (["data.test_files=[11]"], "data.test_files: no recording 11 of qube; allowed: 1..10"),
    (["data.train_files=[1,8]"], "data.test_files: recordings [8] are also training recordings"),
    (["data.t_test=5"], "data.t_test: qube is recorded"),
    (["data.n_train=3"], "data.n_train: applies to data.train_on=model only"),
    (["system.output=beta"], "system.output"),
    (["system=lorenz", "data.train_files=[1]"], "data.train_files: only for recorded systems"),
])
@pytest.mark.slow
def test_bad_recording_keys_are_one_line(tmp_path, args, message) -> None:
    res = _run(tmp_path, *args)
    lines = res.stderr.strip().splitlines()
    assert res.returncode == 2 and message in lines[-1], res.stderr
    assert not (tmp_path / "runs.csv").exists()


@pytest.mark.slow
@pytest.mark.parametrize("method", ["mlp", "ekf"])
def test_estimate_reproduces_the_test_rmse_on_a_recording(tmp_path, method, capsys) -> None:
    assert _run(tmp_path, f"method={method}").returncode == 0
    row = load(tmp_path).iloc[0]
    raw = tmp_path / "rec8.csv"
    raw.write_bytes(gzip.open(RECORDINGS / "example_csv_fin8.csv.gz").read())
    out = tmp_path / "out.csv"
    assert estimate_main([f"{tmp_path}/by_id/{row.run_id}", str(raw), "--out", str(out)]) == 0
    printed = capsys.readouterr().out
    for name in ("theta", "alpha", "theta_dot", "alpha_dot"):
        value = float(printed.split(f"rmse_{name}=")[1].split()[0])
        assert value == pytest.approx(row[f"rmse_{name}"], rel=1e-5)
    written = pd.read_csv(out)
    assert list(written.columns) == ["time", "theta", "alpha", "theta_dot", "alpha_dot"]
    assert written.alpha.abs().max() <= np.pi  # the device's convention: 0 upright, wrapped


def test_the_shipped_study_reaches_its_alpha_target() -> None:
    """results/qube/runs.csv (as `python -m bench.qube` wrote it): wm at its gamma of lowest
    validation loss and the mlp, both trained on the recordings, estimate alpha on the test
    recordings below 0.5 x the constant predictor's RMSE."""
    from bench.studies.qube import TARGET, summary

    df = load(ROOT / "results" / "qube" / "runs.csv")
    ok = df[df.status == "ok"]
    table = summary(ok).set_index(["method", "trained on"])
    recordings = table.xs("recordings", level="trained on")
    wm = [m for m in recordings.index if m.startswith("wm")]
    assert len(wm) == 1 and recordings.loc[wm[0], "alpha_ratio"] < TARGET
    assert recordings.loc["mlp", "alpha_ratio"] < TARGET
    assert (ok[ok.method == "wm"]["method.scale_states"]).all()
