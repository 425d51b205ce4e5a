"""One source of truth for a run: defaults in one record each, every setting in the row, unknown
keys refused, every sweep job checked before the first runs, an identity that follows the code."""

from __future__ import annotations

import dataclasses
import inspect
import shutil
import subprocess
import sys
from pathlib import Path

import pytest
import yaml
from hydra import compose, initialize_config_dir

from bench.config.identity import run_id, training_id
from bench.config.registry import CONF_DIR, options
from bench.config.spec import RunConfig, resolve
from bench.data.datasets import DataConfig
from bench.data.kkl import KKLConfig
from bench.pipeline.execute import LEGACY_COLUMNS, base_row
from bench.records import flatten
from bench.store.results import load
from bench.training.train import TrainConfig
from tests.conftest import FAST, ROOT

METHODS = sorted(options("method"))


def composed(*overrides: str):
    with initialize_config_dir(config_dir=str(CONF_DIR), version_base="1.3"):
        return compose(config_name="config", overrides=list(overrides))


def record_defaults(cls) -> dict:
    out = {}
    for f in dataclasses.fields(cls):
        if f.default is not dataclasses.MISSING:
            out[f.name] = f.default
        elif f.default_factory is not dataclasses.MISSING:
            out[f.name] = f.default_factory()
    return out


def test_each_default_lives_in_one_record() -> None:
    """The YAML files set no default: config.yaml holds no key of its own (only the defaults
    list and Hydra's settings), a method's or system's YAML only its _target_ (and wm's
    interpolation of the top-level gamma), train=adam nothing, train=paper only what differs."""
    top = yaml.safe_load((CONF_DIR / "config.yaml").read_text())
    assert set(top) == {"defaults", "hydra"}
    for group in ("method", "system"):
        for name, path in options(group).items():
            node = yaml.safe_load(path.read_text())
            assert set(node) <= {"_target_", "gamma"}, (group, name, node)
            assert node.get("gamma", "${gamma}") == "${gamma}"
    assert yaml.safe_load((CONF_DIR / "train" / "adam.yaml").read_text()) is None
    paper = yaml.safe_load((CONF_DIR / "train" / "paper.yaml").read_text())
    defaults = record_defaults(TrainConfig)
    assert paper and all(defaults[k] != v for k, v in paper.items())
    # The composed defaults are the records' defaults.
    cfg = composed()
    for key, cls in (("train", TrainConfig), ("data", DataConfig), ("kkl", KKLConfig)):
        assert dict(cfg[key]) == record_defaults(cls), key
    run = record_defaults(RunConfig)
    assert {k: cfg[k] for k in run} == run
    # The observers take no defaults of their own (the Kalman q lived in two places once).
    from methods.kalman_base import KalmanObserver
    from methods.ukf import UKFObserver

    for cls in (KalmanObserver, UKFObserver):
        params = inspect.signature(cls.__init__).parameters
        for name in ("q", "p0", "r_floor", "n_sub", "alpha"):
            if name in params:
                assert params[name].default is inspect.Parameter.empty, (cls, name)


@pytest.mark.parametrize("method", METHODS)
def test_every_setting_has_a_column(tmp_path: Path, method: str) -> None:
    spec = resolve(composed(f"method={method}", f"results_dir={tmp_path}"))
    row = base_row(spec, run_id(spec), tmp_path)
    config = spec.resolved()
    config.pop("results_dir")
    if not spec.trains:  # no network: no training and no certificate settings
        config.pop("train")
        config.pop("lipschitz")
    leaves = flatten("", {k: v for k, v in config.items() if k not in ("system", "method")})
    leaves.update(flatten("system.params", config["system"]["params"]))
    leaves.update(flatten("method", {k: v for k, v in config["method"].items() if k != "_target_"}))
    for key in leaves:
        key = key.removesuffix("._target_")  # an input family: its name is the group's column
        assert LEGACY_COLUMNS.get(key, key) in row, key
    assert row["input"] == row["test_input"] == "zero"


@pytest.mark.slow
def test_rows_of_a_tuning_sweep_differ_in_the_swept_column(tmp_path: Path) -> None:
    res = tmp_path / "res"
    cmd = [sys.executable, "-m", "bench.run", "-m", "method=ekf", "method.q=1e-4,1e-3", "noise=1",
           "data.t_end=40", "data.n_test=1", "data.t_test=30", "data.m=200", "data.burn_in=10",
           f"results_dir={res}", f"hydra.sweep.dir={tmp_path / 'sweep'}"]
    out = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stderr
    df = load(res)
    assert sorted(df["method.q"]) == [1e-4, 1e-3] and df.run_id.is_unique
    assert "method.q=0.0001" in out.stdout and "method.q=0.001" in out.stdout  # the [ok] lines
    # Every descriptive column but the swept one (and the run's own bookkeeping) agrees.
    ignore = {"run_id", "run_dir", "created", "method.q", "test_rmse", "test_mse", "test_smape", "test_smape_component",
              "trivial_rmse",
              "val_mse", "estimate_seconds_per_step",
              "fit_seconds"}
    same = [c for c in df.columns if c not in ignore and not c.startswith("rmse_")
            and df[c].nunique(dropna=False) > 1]
    assert same == [], same
    # A model-mismatch row is told apart from a true-model row.
    spec = resolve(composed("method=ekf", "+method.model.rho=20", f"results_dir={tmp_path}"))
    assert base_row(spec, "x", tmp_path)["method.model.rho"] == 20.0


@pytest.mark.parametrize("override, key", [
    ("+method.foo=3", "method.foo"),
    ("method.foo=3", "method.foo"),
    ("+method.weight=0.1", "method.weight"),  # wm has no weight
    ("+train.foo=1", "train.foo"),
    ("+data.foo=1", "data.foo"),
    ("+foo=1", "foo"),
    ("+system.params.nosuch=1", "system.params.nosuch"),
    ("+system.foo=1", "system.foo"),
    ("threads=0", "threads"),
    ("threads=abc", "threads"),
])
def test_unknown_and_bad_keys_are_refused(run_cli, fast_overrides, tmp_path, capsys, override, key) -> None:
    code = run_cli(*fast_overrides, override)
    err = [line for line in capsys.readouterr().err.strip().splitlines() if not line.startswith("warning:")]
    assert code == 2 and len(err) == 1 and err[0].startswith(f"error: {key}"), err
    assert not (tmp_path / "res" / "runs.csv").exists()


def _experiment_dir(tmp_path: Path, body: str) -> Path:
    conf = tmp_path / "userconf"
    (conf / "experiment").mkdir(parents=True)
    (conf / "experiment" / "bad.yaml").write_text("# @package _global_\n" + body)
    return conf


@pytest.mark.slow
@pytest.mark.parametrize("launcher", ["basic", "batched"])
def test_a_bad_value_in_an_experiment_file_stops_the_sweep_before_any_row(
        run_cli, fast_overrides, tmp_path, capsys, launcher) -> None:
    conf = _experiment_dir(tmp_path, "hydra:\n  sweeper:\n    params:\n      gamma: 1,-1\n")
    code = run_cli("-m", *fast_overrides, f"hydra.searchpath=[file://{conf}]", "+experiment=bad",
                   f"hydra/launcher={launcher}")
    err = [line for line in capsys.readouterr().err.strip().splitlines() if not line.startswith("warning:")]
    assert code == 2 and err == ["error: gamma: must be > 0, got -1.0 (job 1: gamma=-1)"], err
    assert not (tmp_path / "res" / "runs.csv").exists()


@pytest.mark.slow
def test_every_job_of_a_large_sweep_is_checked(run_cli, fast_overrides, tmp_path, capsys) -> None:
    """The first bad job is the 21st of 30, after every good one: each job is composed and checked."""
    code = run_cli("-m", *fast_overrides, "gamma=1,2,-1", "seed=range(0,10)", "noise=0")
    assert code == 2
    last = capsys.readouterr().err.strip().splitlines()[-1]
    assert last == "error: gamma: must be > 0, got -1.0 (job 20: gamma=-1 seed=0)", last
    assert not (tmp_path / "res" / "runs.csv").exists()


@pytest.mark.slow
def test_batched_launcher_reports_a_jobs_own_failure(tmp_path: Path) -> None:
    res = tmp_path / "res"
    base = [sys.executable, "-m", "bench.run", "-m", "hydra/launcher=batched", *FAST,
            f"results_dir={res}", f"hydra.sweep.dir={tmp_path / 'sweep'}"]
    # A run that fails midway is a failed row; the sweep goes on and exits 1.
    out = subprocess.run([*base, "system.params.beta=-5.0,2.6666666666666665"], cwd=ROOT,
                         capture_output=True, text=True, timeout=300)
    assert out.returncode == 1, out.stderr
    assert "1 run(s) of this sweep failed" in out.stderr
    assert sorted(load(res).status) == ["failed:data", "ok"]
    # A job that raises (here: it cannot append to a foreign table) is reported with its own
    # message, not as "exceptions must derive from BaseException".
    foreign = tmp_path / "foreign"
    foreign.mkdir()
    (foreign / "runs.csv").write_text("a,b\n1,2\n")
    out = subprocess.run([*base[:-2], f"results_dir={foreign}", f"hydra.sweep.dir={tmp_path / 's2'}",
                          "seed=0,1"], cwd=ROOT, capture_output=True, text=True, timeout=300)
    assert out.returncode == 1
    assert "columns differ from this suite's" in out.stderr and "BaseException" not in out.stderr


@pytest.mark.slow
def test_run_directories_are_found_from_the_run_id(run_cli, fast_overrides, tmp_path, capsys) -> None:
    from bench.commands.lipschitz import main as lipschitz_main

    assert run_cli(*fast_overrides) == 0
    row = load(tmp_path / "res").iloc[0]
    link = tmp_path / "res" / "by_id" / row.run_id
    assert link.resolve() == Path(row.run_dir).resolve()
    assert str(link) in capsys.readouterr().out  # the summary line names it
    assert (link / "run.yaml").is_file() and (link / "weights.npz").is_file()
    assert lipschitz_main([str(link)]) == 0
    assert f"lip_sdp={row.lip_sdp:.6g}" in capsys.readouterr().out


def test_identity_ignores_paths_and_bookkeeping(tmp_path: Path) -> None:
    a = resolve(composed(*FAST, f"results_dir={tmp_path / 'a'}"))
    b = resolve(composed(*FAST, f"results_dir={tmp_path / 'b'}", "threads=2", "force=true"))
    assert run_id(a) == run_id(b) and training_id(a) == training_id(b)
    c = resolve(composed(*FAST, f"results_dir={tmp_path / 'a'}", "test_noise=1"))
    assert run_id(c) != run_id(a) and training_id(c) == training_id(a)
    d = resolve(composed(*FAST, f"results_dir={tmp_path / 'a'}", "lipschitz.exact=false"))
    assert run_id(d) != run_id(a) and training_id(d) == training_id(a)  # a certificate setting
    mlp = [resolve(composed(*FAST, "method=mlp", f"gamma={g}", f"results_dir={tmp_path}")) for g in (1, 10)]
    assert run_id(mlp[0]) == run_id(mlp[1])  # gamma is not a setting of mlp


def _copy_suite(dst: Path) -> Path:
    for name in ("bench", "methods", "systems", "conf", "hydra_plugins", "README.md"):
        src = ROOT / name
        if src.is_dir():
            shutil.copytree(src, dst / name, ignore=shutil.ignore_patterns("__pycache__"))
        else:
            shutil.copy(src, dst / name)
    return dst


@pytest.mark.slow
def test_an_edit_of_f_gives_fresh_numbers_without_any_flag(tmp_path: Path) -> None:
    """In a temporary copy of the suite: run, edit the README (nothing reruns), edit the Van der
    Pol f (uncommitted, no force, cache on): the run reruns with new trajectories."""
    suite = _copy_suite(tmp_path / "suite")
    res = tmp_path / "res"
    env = {**__import__("os").environ, "PYTHONPATH": str(suite)}
    cmd = [sys.executable, "-m", "bench.run", "system=vanderpol", "method=mlp", *FAST,
           f"results_dir={res}", f"hydra.run.dir={tmp_path / 'run'}"]

    def run() -> subprocess.CompletedProcess:
        out = subprocess.run(cmd, cwd=tmp_path, env=env, capture_output=True, text=True, timeout=300)
        assert out.returncode == 0, out.stderr
        return out

    run()
    first = load(res).iloc[0]
    (suite / "README.md").write_text("edited\n")
    assert "[skip]" in run().stdout
    source = (suite / "systems" / "vanderpol.py").read_text()
    assert "self.mu * (1.0 - x1 * x1) * x2 - x1" in source
    (suite / "systems" / "vanderpol.py").write_text(
        source.replace("self.mu * (1.0 - x1 * x1) * x2 - x1", "self.mu * (1.0 - x1 * x1) * x2 - 2.0 * x1"))
    out = run()
    assert "[ok]" in out.stdout
    df = load(res)
    assert len(df) == 2 and df.run_id.is_unique
    second = df.iloc[1]
    assert second.source_hash != first.source_hash
    assert second.trivial_rmse != first.trivial_rmse  # new trajectories, not the cached ones
    assert second.train_mse != first.train_mse


def test_the_configuration_page_is_current() -> None:
    from bench.config.reference import OUT, page

    assert (ROOT / OUT).read_text() == page(), "run python -m bench.configdoc"


@pytest.mark.parametrize("overrides", [[], ["method=ekf"], ["method=sn", "noise=1"], ["system=qube"],
                                       ["system=vanderpol", "method=mlp", "kkl.A=[[-1,0],[0,-2]]", "kkl.B=[1,1]"]])
def test_run_yaml_is_what_omegaconf_writes(tmp_path, overrides) -> None:
    """run.yaml is written without building an OmegaConf tree, byte for byte OmegaConf.save's."""
    from omegaconf import OmegaConf

    from bench.commands.run import write_yaml

    spec = resolve(composed(*overrides, f"results_dir={tmp_path}"))
    OmegaConf.save(OmegaConf.create(spec.resolved()), tmp_path / "a.yaml")
    write_yaml(spec.resolved(), tmp_path / "b.yaml")
    assert (tmp_path / "a.yaml").read_bytes() == (tmp_path / "b.yaml").read_bytes()


@pytest.mark.slow
def test_the_source_digests_kept_on_disk_are_the_files_own(tmp_path: Path) -> None:
    """bench.store.identity keeps each file's digest and imports on disk, by the hash of its bytes: a
    second process reads them and gets the same source hash; a corrupt cache is ignored; an edit
    of a file's code gives a new hash with the cache in place (the entry is the old bytes'); an
    entry that is not sealed by this user, or not of its kind's form, is recomputed."""
    import os

    mod = tmp_path / "mods"
    mod.mkdir()
    (mod / "usermod.py").write_text("import json\n\n\ndef f(x):\n    return 2 * x\n")
    script = ("import sys; from bench.store.identity import source_hash, _NEW; "
              "print(source_hash(['usermod', 'bench.data.simulate']), len(_NEW))")
    env = {**os.environ, "XDG_CACHE_HOME": str(tmp_path / "xdg"), "PYTHONPATH": f"{mod}:{ROOT}"}

    def digest() -> tuple[str, int]:
        out = subprocess.run([sys.executable, "-c", script], env=env, capture_output=True, text=True, timeout=120)
        assert out.returncode == 0, out.stderr
        value, unwritten = out.stdout.split()
        return value, int(unwritten)

    cache = tmp_path / "xdg" / "kkl-bench" / "source-digests.json"
    first = digest()
    assert cache.exists() and first[1] == 0  # every new entry written
    entries = len(__import__("json").loads(cache.read_text()))
    assert digest() == first and len(__import__("json").loads(cache.read_text())) == entries
    cache.write_text("{not json")
    assert digest() == first
    (mod / "usermod.py").write_text("import json\n\n\ndef f(x):\n    return 3 * x\n")
    assert digest()[0] != first[0]
    (mod / "usermod.py").write_text("import json\n\n\ndef f(x):  # a comment\n    return 2 * x\n")
    assert digest() == first  # new bytes, the same code
    # Entries are keyed by this Python's version and bench.store.identity's own code as well: one planted
    # under another version's key is not read; one under this key is (the cache is what is used).
    import hashlib
    import json

    from bench.store.identity import _KEY

    code = hashlib.sha256((mod / "usermod.py").read_bytes()).hexdigest()
    cache.write_text(json.dumps({f"code:3.0:{_KEY.split(':')[1]}:{code}": ["planted", "x"]}))
    assert digest() == first
    # Entries are sealed with this user's key: one planted without its seal, another file's entry
    # copied under this file's key, or one of the wrong type is not read (and nothing fails).
    assert digest() == first
    sealed_entries = json.loads(cache.read_text())
    own = sealed_entries[f"code:{_KEY}:{code}"]
    (mod / "usermod.py").write_text("import json\n\n\ndef f(x):\n    return 4 * x\n")
    new_code = hashlib.sha256((mod / "usermod.py").read_bytes()).hexdigest()
    changed = digest()
    assert changed[0] != first[0]
    for planted in ({f"code:{_KEY}:{new_code}": ["0" * 64, own[1]]}, {f"code:{_KEY}:{new_code}": own},
                    {f"code:{_KEY}:{new_code}": [["not", "a", "digest"], own[1]]},
                    {f"imports:{_KEY}:usermod:{new_code}": [17, own[1]]}):
        cache.write_text(json.dumps(planted))
        assert digest() == changed


@pytest.mark.slow
def test_a_runs_config_is_checked_without_importing_torch() -> None:
    """bench.run and every method's record import no torch: a sweep's configs are checked and its
    simulations started before this process imports torch (bench.sweep.batched.import_training), which the
    stacks' workers then inherit."""
    script = (
        "import sys, warnings\n"
        "import bench.commands.run\n"
        "from hydra import compose, initialize_config_dir\n"
        "from bench.config.spec import resolve\n"
        "from bench.config.registry import CONF_DIR, options\n"
        "from bench.config.identity import run_id\n"
        "warnings.simplefilter('ignore')\n"
        "with initialize_config_dir(config_dir=str(CONF_DIR), version_base='1.3'):\n"
        "    for m in options('method'):\n"
        "        run_id(resolve(compose(config_name='config', overrides=[f'method={m}', 'results_dir=' + sys.argv[1]])))\n"
        "print(sorted(m for m in ('torch', 'scipy.signal', 'cvxpy') if m in sys.modules))\n"
    )
    import tempfile

    with tempfile.TemporaryDirectory() as tmp:
        out = subprocess.run([sys.executable, "-c", script, tmp], capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == "[]"


def test_the_help_page_lists_every_option_and_examples() -> None:
    """``bench.run --help`` is the suite's page: every built-in system, method and train option,
    the common keys, examples and where the configuration reference is."""
    from bench.config.registry import options

    out = subprocess.run([sys.executable, "-m", "bench.run", "--help"], cwd=ROOT, capture_output=True,
                         text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    lines = {line.split("=", 1)[0].strip(): line for line in out.stdout.splitlines() if "=" in line}
    for group in ("system", "method", "train", "input"):
        listed = lines[group]
        assert all(option in listed for option in options(group)), (group, listed)
    assert "docs/configuration.md" in out.stdout and "Examples:" in out.stdout
    assert "tuning" not in out.stdout  # internal groups are not offered
