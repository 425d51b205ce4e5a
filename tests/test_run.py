"""The Hydra app: compose API, a real subprocess, determinism, bad input, the run directory."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
import torch
from hydra import compose, initialize_config_dir

from bench.config.identity import run_id
from bench.config.registry import CONF_DIR
from bench.config.spec import ConfigError, resolve
from bench.pipeline.execute import base_row, execute
from bench.store.results import COLUMNS, CONTRACT_COLUMNS, load
from bench.training.relu_net import load_weights, numpy_forward, relu_forward
from methods.lbdn import WangManchesterStack
from tests.conftest import FAST, ROOT


def composed(*overrides: str):
    with initialize_config_dir(config_dir=str(CONF_DIR), version_base="1.3"):
        return compose(config_name="config", overrides=list(overrides))


def test_compose_defaults_are_the_papers() -> None:
    spec = resolve(composed())
    assert spec.system.name == "lorenz" and spec.method_name == "wm" and spec.gamma == 10.0
    assert spec.data.t_end == 500 and spec.data.dt == 0.01 and spec.data.m == 2000
    assert spec.data.burn_in == 20 and spec.data.val_fraction == 0.2
    np.testing.assert_array_equal(spec.kkl.A, -np.diag([8.0, 4.0, 2.0, 1.0]))
    np.testing.assert_array_equal(spec.kkl.B, np.ones(4))
    assert spec.method.hidden == [8, 8] and spec.test_noise == spec.noise
    paper = resolve(composed("train=paper"))
    assert (paper.train.optimizer, paper.train.lr, paper.train.epochs) == ("sgd", 1e-3, 300)


def test_same_config_and_seed_give_the_same_row(tmp_path: Path) -> None:
    spec = resolve(composed(*FAST, "noise=1", f"results_dir={tmp_path}"))
    rows = []
    for name in ("a", "b"):
        d = tmp_path / name
        d.mkdir()
        rows.append(execute(spec, d, base_row(spec, run_id(spec), d, "")))
    drop = {"run_dir", "created", "fit_seconds", "lip_seconds", "estimate_seconds_per_step", "fit_cached"}
    assert rows[0]["status"] == "ok"
    assert {k: v for k, v in rows[0].items() if k not in drop} == {
        k: v for k, v in rows[1].items() if k not in drop}
    other = resolve(composed(*FAST, "noise=1", "seed=1", f"results_dir={tmp_path}"))
    assert run_id(other) != run_id(spec)


@pytest.mark.slow
def test_cli_run_writes_row_and_run_dir(run_cli, fast_overrides: list[str], tmp_path: Path) -> None:
    assert run_cli(*fast_overrides, "method=wm", "gamma=10") == 0
    df = load(tmp_path / "res" / "runs.csv")
    assert list(df.columns)[:len(COLUMNS)] == COLUMNS and len(df) == 1
    row = df.iloc[0]
    assert row.status == "ok" and row.method == "wm" and row.gamma == 10 and row.n_params == 292
    assert row.test_rmse > 0 and row.train_mse > 0 and row.val_mse > 0
    # Certificates on the trained network.
    assert row.lip_lower <= row.lip_sdp <= row.lip_pon
    assert row.lip_lower <= row.lip_exact * (1 + 1e-9) and row.lip_exact <= row.lip_sdp * (1 + 1e-9)
    assert row.lip_exact_seconds > 0
    assert row.lip_sdp <= 10.0 * (1 + 1e-5)
    assert row.h2_norm == pytest.approx(np.sqrt(1 / 16 + 1 / 8 + 1 / 4 + 1 / 2))
    assert row.lip_T > 0 and row.bound >= row.train_mse and row.lip_seconds > 0
    assert np.isfinite(row.bound_heldout) and row.bound_heldout > row.test_mse  # Hoeffding's margin is positive
    run_dir = Path(row.run_dir)
    for name in (".hydra/config.yaml", "metrics.json", "model.pt", "weights.npz"):
        assert (run_dir / name).is_file(), name
    metrics = json.loads((run_dir / "metrics.json").read_text())
    assert metrics["run_id"] == row.run_id and metrics["test_rmse"] == pytest.approx(row.test_rmse)
    # weights.npz reproduces the trained model (the direct parameters through Definitions 1-2).
    state = torch.load(run_dir / "model.pt")["direct"]
    net = WangManchesterStack(4, [8, 8], 3, torch.tensor([10.0], dtype=torch.float64))
    net.load_state_dict({k: v.unsqueeze(0) for k, v in state.items()})
    z = torch.randn(1, 300, 4, dtype=torch.float64)
    with torch.no_grad():
        expected = relu_forward(z, net.explicit())[0].numpy()
    np.testing.assert_allclose(numpy_forward(z[0].numpy(), load_weights(run_dir / "weights.npz")),
                               expected, atol=1e-12)
    # mlp: gamma empty, same columns.
    assert run_cli(*fast_overrides, "method=mlp") == 0
    df = load(tmp_path / "res" / "runs.csv")
    assert len(df) == 2 and df.iloc[1].method == "mlp" and pd.isna(df.iloc[1].gamma)
    mlp = df.iloc[1]
    assert mlp.lip_lower <= mlp.lip_sdp <= mlp.lip_pon


@pytest.mark.slow
def test_rerun_skips_ok_runs_and_force_redoes(run_cli, fast_overrides: list[str], tmp_path: Path) -> None:
    assert run_cli(*fast_overrides) == 0
    first = load(tmp_path / "res")
    assert run_cli(*fast_overrides) == 0
    assert len(load(tmp_path / "res")) == 1
    assert run_cli(*fast_overrides, "force=true") == 0
    redone = load(tmp_path / "res")
    # force redoes the run and its new row replaces the old one: each run stands once.
    assert len(redone) == 1 and redone.run_id[0] == first.run_id[0]
    assert redone.run_dir[0] != first.run_dir[0]


@pytest.mark.parametrize(
    "override, key",
    [
        ("gamma=0", "gamma"),
        ("gamma=-1", "gamma"),
        ("gamma=nan", "gamma"),
        ("gamma=inf", "gamma"),
        ("gamma=abc", "gamma"),
        ("system=nosuch", "system"),
        ("method=nosuch", "method"),
        ("kkl.A=[[1,0],[0,-1]]", "kkl.A"),
        ("kkl.A=[[-1,0],[0,-1]]", "kkl.A"),  # with B = ones: uncontrollable
        ("noise=-1", "noise"),
        ("test_noise=-0.5", "test_noise"),
        ("seed=1.5", "seed"),
        ("train.epochs=0", "train.epochs"),
        ("train.lr=-1", "train.lr"),
        ("data.val_fraction=1.0", "data.val_fraction"),
        ("method.hidden=[]", "method.hidden"),
        ("foo=1", "foo"),
        ("method.weight=0.1", "method.weight"),  # wm has no weight
        ("data.m=abc", "data.m"),
        ("data.burn_in=600", "data.burn_in"),
        ("kkl.A=[[-1,0,0],[0,-2,0]]", "kkl.A"),
        ("train.optimizer=lbfgs", "train.optimizer"),
        ("train=nosuch", "train"),
        ("results_dir=/proc/forbidden", "results_dir"),
        ("gamma=1,-1", "gamma"),  # one bad value stops the whole sweep
        ("kkl.A=hello", "kkl.A"),
        ("kkl.A=[[-1,0],[0]]", "kkl.A"),
        ("kkl.A={a:1}", "kkl.A"),
        ("kkl.B=oops", "kkl.B"),
        ("~gamma", "method.gamma"),  # a key the method reads
        ("threads=100000", "threads"),
        ("hydra/launcher=nosuch", "hydra/launcher"),
        ("results_dir=", "results_dir"),
    ],
)
def test_bad_input_stops_with_one_line(run_cli, fast_overrides, tmp_path, capsys, override, key) -> None:
    overrides = list(fast_overrides)
    if override.startswith("kkl.A=[[1") or override.startswith("kkl.A=[[-1,0],"):
        overrides.append("kkl.B=[1,1]")
    if override.startswith("results_dir"):
        overrides = [o for o in overrides if not o.startswith("results_dir")]
    code = run_cli(*overrides, override)
    if override == "results_dir=":
        assert not list(Path("/").glob("by_id"))
    err = capsys.readouterr().err.strip().splitlines()
    err = [line for line in err if not line.startswith("warning:")]
    assert code != 0
    assert len(err) == 1 and err[0].startswith(f"error: {key}"), err
    assert not (tmp_path / "res" / "runs.csv").exists()


def test_an_unwritable_run_dir_is_one_line(tmp_path: Path, capsys) -> None:
    from bench.commands.run import check_output_dirs

    with pytest.raises(SystemExit) as exc:
        check_output_dirs(["hydra.run.dir=/proc/nope"])
    assert exc.value.code == 2
    assert capsys.readouterr().err.startswith("error: hydra.run.dir: must be a writable folder")
    check_output_dirs([f"hydra.run.dir={tmp_path / 'fine'}"])  # a folder it can make: fine
    assert (tmp_path / "fine").is_dir()


def test_a_badly_scaled_but_controllable_pair_is_accepted() -> None:
    """PBH on B's columns and then the rows scaled to a largest entry of 1: entries of 1e300
    beside 1 (in A or in B) do not hide the rank; a pair that is not controllable still is not."""
    import numpy as np

    from bench.data.kkl import KKLError, check_pair

    check_pair(np.array([[-1e300, 0], [0, -1.0]]), np.array([1.0, 1.0]))
    check_pair(np.array([[-2.0, 0], [0, -1.0]]), np.array([1e300, 1e300]))
    check_pair(np.array([[-2.0, 0], [0, -1.0]]), np.array([1e-300, 1e-300]))
    with pytest.raises(KKLError, match="controllable"):
        check_pair(np.array([[-1e300, 0], [0, -1.0]]), np.array([1.0, 0.0]))


def test_a_test_noise_that_overflows_fails_at_evaluate(run_cli, fast_overrides, tmp_path) -> None:
    assert run_cli(*fast_overrides, "test_noise=1e300", "lipschitz.exact=false") == 1
    assert load(tmp_path / "res").status[0] == "failed:evaluate"


def test_resolve_raises_config_error() -> None:
    with pytest.raises(ConfigError, match="gamma"):
        resolve(composed("gamma=-3"))


@pytest.mark.slow
def test_real_subprocess_and_multirun(tmp_path: Path) -> None:
    res = tmp_path / "res"
    cmd = [sys.executable, "-m", "bench.run", "-m", "method=wm,mlp", *FAST, f"results_dir={res}"]
    out = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stderr
    df = load(res / "runs.csv")
    assert sorted(df.method) == ["mlp", "wm"] and set(df.status) == {"ok"}
    assert "[ok] lorenz wm" in out.stdout
    bad = subprocess.run([sys.executable, "-m", "bench.run", "gamma=-1", f"results_dir={res}"],
                         cwd=ROOT, capture_output=True, text=True, timeout=120)
    assert bad.returncode == 2 and bad.stderr.strip() == "error: gamma: must be > 0, got -1.0"
    assert len(load(res / "runs.csv")) == 2
    assert set(CONTRACT_COLUMNS) <= set(df.columns)


@pytest.mark.parametrize("override, suggestion", [("gama=10", "gamma"), ("train.epoch=10", "train.epochs"),
                                                  ("hidden=[8]", "method.hidden"), ("method.hiden=[8]", "method.hidden")])
def test_an_unknown_key_gets_did_you_mean_and_the_allowed_keys(run_cli, fast_overrides, capsys, override,
                                                               suggestion) -> None:
    assert run_cli(*fast_overrides, override) == 2
    err = [line for line in capsys.readouterr().err.strip().splitlines() if not line.startswith("warning:")]
    assert len(err) == 1 and f"did you mean {suggestion}?" in err[0] and "allowed" in err[0], err


@pytest.mark.parametrize("args, line", [
    (["method=wmm"], "error: method: must be one of aol, edmd, ekf, gru, kernel, kkl_learned, kpca_kkl, mlp, orth, pf, pon, sindy_ekf, sindy_ukf, sn, ssm, ukf, wm; got 'wmm' (did you mean wm?)"),
    (["seed=99999999999999999999999"], "error: seed: must be an integer <= 4294967295, got 99999999999999999999999"),
    (["-m", "seed=0,1", "hydra/launcher=batched", "hydra.launcher.n_jobs=abc"],
     "error: hydra.launcher.n_jobs: Value 'abc' of type 'str' could not be converted to Integer"),
    (["-m", "seed=0,1", "hydra.sweeper.max_batch_size=abc"],
     "error: hydra.sweeper.max_batch_size: Value 'abc' of type 'str' could not be converted to Integer"),
    (["hydra.run.dir=BLOCKED"], "error: hydra.run.dir: BLOCKED/run.yaml is a folder, where the run writes its "
                                "file run.yaml; give another folder"),
    (["test_input.amplitude=3"], "error: test_input.amplitude: test_input=same tests on the training's input, "
                                 "keys and all; choose a family to set its keys (test_input=sinusoid "
                                 "test_input.amplitude=...)"),
    (["kkl.bessel_order=500"], "error: kkl.bessel_order, kkl.bessel_cutoff: no filter can be computed from these "
                               "values (RuntimeError: Root-finding calculation failed); scipy's Bessel poles are "
                               "found up to about order 80, at a cut-off far from overflow"),
    (["kkl.bessel_order=4", "kkl.bessel_cutoff=1e300", "kkl.A=null", "kkl.B=null"],
     "error: kkl.bessel_order, kkl.bessel_cutoff: no filter can be computed from these values (OverflowError: "
     "(34, 'Numerical result out of range')); scipy's Bessel poles are found up to about order 80, at a "
     "cut-off far from overflow"),
    (["kkl.B=[1,0,0,0]"], "error: kkl.A, kkl.B: (A, B) must be controllable (PBH rank < n_z at "
                          "an eigenvalue of A, to 1e-10 relative)"),
    (["-m", "seed=0,1", "--cfg", "job"], "error: -m and --cfg: one mode at a time (--cfg and --info print the "
                                         "config of one run and run nothing: drop -m to see the first job's)"),
])
def test_bad_values_modes_and_plugin_settings_stop_in_one_line(run_cli, fast_overrides, tmp_path, capsys,
                                                               args, line) -> None:
    """A mistyped group value gets a "did you mean", a seed that no table column holds is refused,
    the launcher's and sweeper's settings are checked before Hydra runs, and two modes at once are one
    line (each was Hydra's multi-line message or a traceback)."""
    blocked = tmp_path / "blocked"
    (blocked / "run.yaml").mkdir(parents=True)
    args = [a.replace("BLOCKED", str(blocked)) for a in args]
    assert run_cli(*fast_overrides, *args) == 2
    err = [ln for ln in capsys.readouterr().err.strip().splitlines() if not ln.startswith("warning:")]
    assert err == [line.replace("BLOCKED", str(blocked))]
    assert not (tmp_path / "res" / "runs.csv").exists()


def test_a_cached_training_says_fit_cached_and_a_key_that_does_not_apply_says_so(
        run_cli, fast_overrides, tmp_path, capsys) -> None:
    assert run_cli(*fast_overrides, "lipschitz.exact=false") == 0
    capsys.readouterr()
    assert run_cli(*fast_overrides, "lipschitz.exact=false", "force=true") == 0
    out = capsys.readouterr().out
    assert "fit=cached" in out and load(tmp_path / "res").fit_cached.iloc[0]
    assert run_cli(*fast_overrides, "method=mlp", "gamma=3") == 0
    capsys.readouterr()
    assert run_cli(*fast_overrides, "method=mlp", "gamma=30") == 0
    assert "gamma does not apply to mlp" in capsys.readouterr().out


@pytest.mark.slow
def test_the_readmes_default_run_prints_what_the_readme_shows(tmp_path) -> None:
    """``python -m bench.run`` (the paper's default) ends with the README's line, every number of
    it; the seconds and the run id are what they are."""
    import re

    readme = (ROOT / "README.md").read_text()
    shown = next(line for line in readme.splitlines() if line.startswith("[ok] lorenz wm gamma=10"))
    out = subprocess.run([sys.executable, "-m", "bench.run", f"results_dir={tmp_path / 'outputs'}",
                          f"hydra.run.dir={tmp_path / 'run'}"], cwd=tmp_path, capture_output=True, text=True,
                         timeout=600, env={**os.environ, "PYTHONPATH": str(ROOT)})
    assert out.returncode == 0, out.stderr[-2000:]
    printed = next(line for line in out.stdout.splitlines() if line.startswith("[ok]"))

    def masked(line: str) -> str:
        line = re.sub(r"fit=[0-9.]+s", "fit=Ts", line)
        return re.sub(r"-> \S+ \S+$", "-> RUN_ID", line)

    assert masked(printed) == masked(shown)
