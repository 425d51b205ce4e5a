"""The Hydra entry point: ``python -m bench.run system=lorenz method=wm gamma=10``.

One run: validate the config (nothing happens before it passes) -> data -> fit -> evaluate ->
one row appended to ``${results_dir}/runs.csv``; the run directory keeps ``.hydra/``,
``metrics.json``, the trained model and (neural methods) ``weights.npz``.
"""

from __future__ import annotations

import datetime as _dt
import hashlib
import itertools
import json
import math
import sys
import traceback
import warnings
from pathlib import Path
from typing import Any

import hydra
import numpy as np
import torch
from hydra.core.hydra_config import HydraConfig
from hydra.experimental.callback import Callback
from hydra.types import RunMode
from omegaconf import DictConfig
from omegaconf.errors import ConfigAttributeError

import bench.schema  # noqa: F401 - registers the structured-config schemas
from bench.bound import generalization_bound, immersion_lipschitz
from bench.config import NEURAL_METHODS, ConfigError, RunSpec, resolve
from bench.data import Dataset, dataset_for
from bench.fitcache import load_certificate, load_fit, save_certificate, save_fit
from bench.kkl import h2_norm
from bench.lipschitz import Certificate, certify
from bench.metrics import evaluate
from bench.results import TABLE_NAME, append_row, ok_run_ids
from bench.version import code_version
from methods.base import NeuralKKLObserver

CONF_DIR = Path(__file__).resolve().parent.parent / "conf"
GROUPS = ("system", "method", "train")


def spec_identity(spec: RunSpec) -> dict[str, Any]:
    """What defines a run's result (paths and bookkeeping keys excluded)."""
    from dataclasses import asdict

    system_params = {k: v for k, v in asdict(spec.system).items()
                     if isinstance(v, (int, float)) and k not in ("n",)}
    return {
        "system": spec.system.name, "system_params": system_params, "method": spec.method,
        "method_cfg": spec.method_cfg, "gamma": spec.gamma, "weight": spec.weight,
        "noise": spec.noise, "test_noise": spec.test_noise, "seed": spec.seed,
        "data": asdict(spec.data), "train": asdict(spec.train) if spec.method in NEURAL_METHODS else None,
        "kkl_A": spec.kkl.A.tolist(), "kkl_B": spec.kkl.B.tolist(), "alpha": spec.alpha,
        "experiment": spec.experiment, "code": code_version(),
    }


def _hash(obj: Any, digits: int) -> str:
    return hashlib.sha256(json.dumps(obj, sort_keys=True, default=str).encode()).hexdigest()[:digits]


def run_id(spec: RunSpec) -> str:
    """A 12-hex-digit hash of the resolved config and the code version."""
    return _hash(spec_identity(spec), 12)


def training_id(spec: RunSpec) -> str:
    """What defines a training: the run's identity without its test environment."""
    ident = spec_identity(spec)
    ident.pop("test_noise")
    ident.pop("experiment")
    ident["data"] = {k: v for k, v in ident["data"].items() if k not in ("n_test", "t_test")}
    return _hash(ident, 20)


def base_row(spec: RunSpec, rid: str, run_dir: Path, experiment: str) -> dict[str, Any]:
    return {
        "run_id": rid, "status": "ok", "system": spec.system.name, "method": spec.method,
        "gamma": spec.gamma, "weight": spec.weight, "noise": spec.noise,
        "test_noise": spec.test_noise, "seed": spec.seed, "run_dir": str(run_dir),
        "experiment": experiment, "hidden": "-".join(map(str, spec.hidden)) or None,
        "optimizer": spec.train.optimizer if spec.method in NEURAL_METHODS else None,
        "epochs": spec.train.epochs if spec.method in NEURAL_METHODS else None,
        "n_z": spec.kkl.n_z, "code_version": code_version(), "torch_version": torch.__version__,
        "created": _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds"),
    }


_LIP_T: dict[tuple[bytes, bytes], float] = {}


def network_certificate(spec: RunSpec, weights: list, data: Dataset) -> Certificate:
    """The trained network's Lipschitz constants (``certify``: LipSDP verified in float64),
    computed once per training: with the cache on, a run that shares the training with an
    earlier one (another test noise, or the batched sweep's prefit) reads them back."""
    cache_dir = spec.cache_dir
    key = training_id(spec)
    cert = load_certificate(cache_dir, key) if cache_dir is not None else None
    if cert is None:
        cert = certify(weights, points=data.z_train, seed=spec.seed)
        if cache_dir is not None:
            save_certificate(cache_dir, key, cert)
    return cert


def certificates(spec: RunSpec, weights: list, data: Dataset, train_mse: float) -> dict[str, Any]:
    """The Lipschitz columns and Theorem 1's bound of a trained network (issue 4)."""
    cert = network_certificate(spec, weights, data)
    h2 = h2_norm(spec.kkl.A, spec.kkl.B)
    key = (data.x_train.tobytes(), data.z_train_clean.tobytes())
    if key not in _LIP_T:  # lip_T depends on the noiseless sample only: once per training set
        if len(_LIP_T) > 64:
            _LIP_T.clear()
        _LIP_T[key] = immersion_lipschitz(data.z_train_clean, data.x_train)
    lip_T = _LIP_T[key]
    D = float(np.linalg.norm(data.x_train, axis=1).max())
    bound = generalization_bound(train_mse, cert.lip_sdp, lip_T, D, len(data.x_train), h2,
                                 spec.noise, spec.data.dt, spec.alpha, data.eps)
    return {"lip_pon": cert.lip_pon, "lip_sdp": cert.lip_sdp, "lip_lower": cert.lip_lower,
            "lip_seconds": cert.seconds, "sdp_method": cert.sdp_method, "h2_norm": h2,
            "lip_T": lip_T, "lip_D": D, "lip_eps": data.eps, "bound": bound}


def execute(spec: RunSpec, run_dir: Path, row: dict[str, Any]) -> dict[str, Any]:
    """Data -> fit -> evaluate; a failure at any stage ends in a row whose status names it."""
    from methods import build_observer

    info: dict[str, Any] = {}
    stage = "data"
    cache_dir = spec.cache_dir
    try:
        data = dataset_for(spec)
        stage = "fit"
        observer = build_observer(spec)
        cacheable = cache_dir is not None and isinstance(observer, NeuralKKLObserver)
        key = training_id(spec)
        report = load_fit(cache_dir, key, observer) if cacheable else None
        info["fit_cached"] = report is not None
        if report is None:
            report = observer.fit(data)
            if cacheable:
                save_fit(cache_dir, key, observer, report)
        row.update(train_mse=report.train_mse, val_mse=report.val_mse, n_params=report.n_params,
                   fit_seconds=report.fit_seconds)
        info["history"] = report.history
        stage = "evaluate"
        row.update(evaluate(observer, data, generalized=spec.method in NEURAL_METHODS))
        if spec.method in NEURAL_METHODS:
            stage = "certificate"
            row.update(certificates(spec, observer.weights, data, row["train_mse"]))
        stage = "save"
        observer.save(run_dir)
        if spec.save_estimates:
            np.savez(run_dir / "estimates.npz", t=data.t_test, x=data.x_test[0],
                     x_hat=observer.estimate(data.t_test, data.y_test[:1])[0], k_burn=data.k_burn)
        if spec.save_sample:
            np.savez(run_dir / "sample.npz", z=np.concatenate([data.z_train, data.z_val]),
                     x=np.concatenate([data.x_train, data.x_val]))
    except Exception as exc:  # a failure midway is recorded, never lost
        row["status"] = f"failed:{stage}"
        info["error"] = f"{type(exc).__name__}: {exc}"
        info["traceback"] = traceback.format_exc()
        print(f"[{row['status']}] {info['error']}", file=sys.stderr)
    for key in ("train_mse", "val_mse", "test_rmse"):
        v = row.get(key)
        if v is not None and not math.isfinite(v):
            row["status"] = f"failed:{stage}"
    metrics = {**row, "hyper": spec.method_cfg, "data": vars(spec.data), "kkl_A": spec.kkl.A.tolist(),
               "kkl_B": spec.kkl.B.tolist(), **info}
    (run_dir / "metrics.json").write_text(json.dumps(metrics, indent=1, default=str))
    return row


def summary(row: dict[str, Any]) -> str:
    def fmt(key: str) -> str:
        v = row.get(key)
        return f"{key}={v:.4g}" if isinstance(v, float) else f"{key}=-"

    gamma = f" gamma={row['gamma']:g}" if row.get("gamma") is not None else ""
    weight = f" weight={row['weight']:g}" if row.get("weight") is not None else ""
    return (f"[{row['status']}] {row['system']} {row['method']}{gamma}{weight} noise={row['noise']:g} "
            f"test_noise={row['test_noise']:g} seed={row['seed']}: {fmt('train_mse')} "
            f"{fmt('val_mse')} {fmt('test_rmse')} {fmt('lip_sdp')} fit={row.get('fit_seconds') or 0:.1f}s "
            f"-> {row['run_id']}")


@hydra.main(config_path=str(CONF_DIR), config_name="config", version_base="1.3")
def task(cfg: DictConfig) -> str:
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        try:
            spec = resolve(cfg)
        except ConfigError as exc:
            print(f"error: {exc}", file=sys.stderr)
            sys.exit(2)
    hc = HydraConfig.get()
    if hc.mode != RunMode.MULTIRUN or hc.job.num == 0:  # once per sweep, not once per job
        for w in caught:
            print(f"warning: {w.message}", file=sys.stderr)
    run_dir = Path(hc.runtime.output_dir)
    rid = run_id(spec)
    table = spec.results_dir / TABLE_NAME
    if not spec.force and rid in ok_run_ids(table):
        print(f"[skip] {spec.system.name} {spec.method} seed={spec.seed}: run {rid} already has an "
              f"ok row in {table} (force=true redoes it)")
        return "skipped"
    torch.set_num_threads(int(cfg.get("threads", 1)))
    np.seterr(all="ignore")
    row = execute(spec, run_dir, base_row(spec, rid, run_dir, spec.experiment))
    append_row(table, row)
    print(summary(row))
    if row["status"] != "ok":
        if hc.mode == RunMode.MULTIRUN:
            with open(Path(hc.sweep.dir) / "failed_runs.txt", "a") as fh:
                fh.write(f"{rid} {row['status']} {run_dir}\n")
        else:
            sys.exit(1)
    return row["status"]


def _available(group: str) -> list[str]:
    return sorted(p.stem for p in (CONF_DIR / group).glob("*.yaml"))


def check_group_choices(argv: list[str]) -> None:
    """One-line errors for an unknown config-group choice (Hydra's own message spans lines)."""
    for arg in argv:
        if arg.startswith("-") or "=" not in arg:
            continue
        key, value = arg.split("=", 1)
        key = key.lstrip("+~")
        if key in GROUPS:
            allowed = _available(key)
            for choice in value.split(","):
                if choice and choice not in allowed:
                    print(f"error: {key}: must be one of {', '.join(allowed)}; got {choice!r}",
                          file=sys.stderr)
                    sys.exit(2)


MAX_VALIDATED_COMBINATIONS = 2000


def _hydra_error_line(exc: BaseException) -> str:
    """One line from a Hydra/OmegaConf composition error, naming the key."""
    cause = exc.__cause__ or exc
    key = getattr(cause, "full_key", None)
    first = str(cause).strip().splitlines()[0] if str(cause).strip() else type(cause).__name__
    if key:
        if isinstance(cause, ConfigAttributeError):
            return f"{key}: unknown key ({first}); to add a key use +{key}=VALUE"
        return f"{key}: {first}"
    return " ".join(str(exc).split())


def validate_argv(argv: list[str]) -> None:
    """Compose and check every run a command line asks for (each combination of a sweep) before
    any of them starts; a bad input ends the process with one line and exit code 2."""
    from hydra import compose, initialize_config_dir
    from hydra.core.override_parser.overrides_parser import OverridesParser
    from hydra.errors import HydraException
    from omegaconf.errors import OmegaConfBaseException

    if any(a in ("--cfg", "-c", "--help", "-h", "--hydra-help", "--info", "-i", "--shell-completion",
                 "-sc", "--config-dir", "-cd", "--config-path", "-cp", "--config-name", "-cn",
                 "--experimental-rerun") for a in argv):
        return  # Hydra's own informational / redirected modes
    check_group_choices(argv)
    args = [a for a in argv if not a.startswith("-")]
    try:
        parsed = OverridesParser.create().parse_overrides(args)
    except HydraException as exc:
        print(f"error: {' '.join(str(exc).split())}", file=sys.stderr)
        sys.exit(2)
    choices: list[list[str]] = []
    for o in parsed:
        if o.key_or_group.startswith("hydra"):
            continue
        if o.is_sweep_override():
            key = o.get_key_element()
            choices.append([f"{key}={v}" for v in o.sweep_string_iterator()])
        else:
            choices.append([o.input_line])
    with initialize_config_dir(config_dir=str(CONF_DIR), version_base="1.3"):
        for n, combo in enumerate(itertools.product(*choices)):
            if n >= MAX_VALIDATED_COMBINATIONS:
                break
            try:
                cfg = compose(config_name="config", overrides=list(combo))
            except (HydraException, OmegaConfBaseException) as exc:
                print(f"error: {_hydra_error_line(exc)}", file=sys.stderr)
                sys.exit(2)
            try:
                with warnings.catch_warnings():
                    warnings.simplefilter("ignore")
                    resolve(cfg)
            except ConfigError as exc:
                print(f"error: {exc}", file=sys.stderr)
                sys.exit(2)


class SweepFailureReport(Callback):
    """At the end of a multirun: say how many runs failed and exit non-zero if any did."""

    def on_multirun_end(self, config: DictConfig, **kwargs: Any) -> None:
        path = Path(config.hydra.sweep.dir) / "failed_runs.txt"
        if path.exists():
            lines = [line for line in path.read_text().splitlines() if line.strip()]
            if lines:
                print(f"{len(lines)} run(s) of this sweep failed; see {path}", file=sys.stderr)
                sys.exit(1)


def cli() -> None:
    validate_argv(sys.argv[1:])
    task()


if __name__ == "__main__":
    cli()
