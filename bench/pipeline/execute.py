"""One run of a checked :class:`bench.config.spec.RunSpec`: data -> fit -> evaluate -> certificates,
and the row it writes (every setting of the run has a column, see :func:`setting_columns`)."""

from __future__ import annotations

import datetime as _dt
import hashlib
import json
import math
import sys
import traceback
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
import pandas as pd
import torch

from bench.certificates.bound import (
    generalization_bound,
    generalization_bound_corrected,
    heldout_bound,
    immersion_lipschitz,
    loss_range,
)
from bench.certificates.config import LipschitzConfig
from bench.certificates.lipsdp import Certificate, certify_many
from bench.config.identity import run_source, training_id
from bench.data.datasets import Dataset
from bench.data.kkl import h2_norm
from bench.pipeline.data import dataset_for, validation_trajectory
from bench.pipeline.fitcache import (
    FIT_CACHES,
    load_certificate,
    load_immersion,
    save_certificate,
    save_immersion,
)
from bench.pipeline.metrics import estimate, estimate_calls, evaluate
from bench.records import flatten
from bench.stages import stage
from bench.store.identity import certificate_key
from bench.store.version import code_version

if TYPE_CHECKING:
    from bench.config.spec import RunSpec

# Settings whose column is a fixed column of the table (the contract's and the suite's extras),
# not a dotted one: the method's gamma and weight, its widths, the optimizer and the epochs.
LEGACY_COLUMNS = {"method.gamma": "gamma", "method.weight": "weight", "method.hidden": "hidden",
                  "train.optimizer": "optimizer", "train.epochs": "epochs"}


def setting_columns(spec: RunSpec) -> dict[str, Any]:
    """Every setting of the run, one column each: the top-level keys by name (``alpha``,
    ``threads``, ...), the groups' keys by their dotted config key (``system.params.rho``,
    ``method.q``, ``method.model.rho``, ``train.lr``, ``data.m``, ``kkl.A``), the few in
    :data:`LEGACY_COLUMNS` under their older names. ``train.*`` is empty for methods that do
    not train."""
    config = spec.resolved()
    for key in ("gamma", "results_dir"):  # gamma: the method's, if it has one; the path: run_dir
        del config[key]
    for group in ("system", "method"):
        del config[group]["_target_"]
    families = {"input": spec.input.name, "test_input": spec.test_input.name}  # the groups' columns
    for group in families:  # their keys dotted
        del config[group]["_target_"]
    if not spec.trains:  # no network: no training and no certificate settings
        del config["train"]
        del config["lipschitz"]
    cols = {**families, **flatten("", config)}
    if "hidden" in config["method"]:
        cols["method.hidden"] = "-".join(map(str, config["method"]["hidden"]))
    return {LEGACY_COLUMNS.get(k, k): v for k, v in cols.items()}


def base_row(spec: RunSpec, rid: str, run_dir: Path, experiment: str | None = None) -> dict[str, Any]:
    """The row's identity and settings before anything runs (status ``ok`` until a stage fails)."""
    row = {
        "run_id": rid, "status": "ok", "system": spec.system.name, "method": spec.method_name,
        "gamma": spec.gamma, "weight": spec.weight, "noise": spec.noise,
        "test_noise": spec.test_noise, "seed": spec.seed, "run_dir": str(run_dir),
        "hidden": None, "optimizer": None, "epochs": None,
        "n_z": spec.kkl.n_z, "code_version": code_version(), "source_hash": run_source(spec),
        "torch_version": torch.__version__,
        "created": _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds"),
    }
    row.update(setting_columns(spec))
    if experiment is not None:
        row["experiment"] = experiment
    return row


_LIP_T: dict[str, float] = {}


def immersion_constant(spec: RunSpec, data: Dataset) -> float:
    """lip_T of the run's training set (``immersion_lipschitz``: it depends on the noiseless
    sample only), once per training set: kept in memory and, with the cache on, on disk (a
    batched sweep computes it while it prepares the data, and its jobs read it back)."""
    digest = hashlib.sha256()
    for a in (data.x_train, data.z_train_clean):
        digest.update(repr(a.shape).encode())
        digest.update(np.ascontiguousarray(a, dtype=np.float64).tobytes())
    key = digest.hexdigest()[:24]
    if key not in _LIP_T:
        value = load_immersion(spec.cache_dir, key) if spec.cache_dir is not None else None
        if value is None:
            value = immersion_lipschitz(data.z_train_clean, data.x_train)
            if spec.cache_dir is not None:
                save_immersion(spec.cache_dir, key, value)
        if len(_LIP_T) > 64:
            _LIP_T.clear()
        _LIP_T[key] = value
    return _LIP_T[key]


def network_certificate(spec: RunSpec, weights: list, data: Dataset,
                        log_multipliers: list[np.ndarray] | None = None) -> Certificate:
    """The trained network's Lipschitz constants (``certify``: LipSDP verified in float64, with
    the logarithms of the network's own structural multipliers as one more candidate), computed once per network:
    with the cache on, a run whose network has the same bytes (another test noise, or the batched
    sweep's prefit) reads them back."""
    return network_certificates([spec], [weights], [data], [log_multipliers])[0]


def network_certificates(specs: list[RunSpec], weights: list[list], datas: list[Dataset],
                         log_multipliers: list[list[np.ndarray] | None]) -> list[Certificate]:
    """:func:`network_certificate` of several networks (a trained stack): the ones the cache
    lacks are certified together (``certify_many``: their lower bounds as one stack)."""
    keys = [certificate_key(w, d.z_train, s.seed, m, s.lipschitz.values())
            for s, w, d, m in zip(specs, weights, datas, log_multipliers)]
    certs = [load_certificate(s.cache_dir, k, w) if s.cache_dir is not None else None
             for s, k, w in zip(specs, keys, weights)]
    todo = [i for i, c in enumerate(certs) if c is None]
    by_config: dict[LipschitzConfig, list[int]] = {}
    for i in todo:
        by_config.setdefault(specs[i].lipschitz, []).append(i)
    for config, idx in by_config.items():
        with stage("certificates"):
            new = certify_many([weights[i] for i in idx], [datas[i].z_train for i in idx],
                               [specs[i].seed for i in idx], log_multipliers=[log_multipliers[i] for i in idx],
                               config=config)
        for i, cert in zip(idx, new):
            certs[i] = cert
            if specs[i].cache_dir is not None:
                save_certificate(specs[i].cache_dir, keys[i], cert)
    return certs  # type: ignore[return-value]


def estimate_ahead(specs: list[RunSpec]) -> None:
    """Estimate the test and validation trajectories of the model-based filters among ``specs``
    in lockstep (``methods.kalman_base.estimate_together``: one batch per method, model and
    grid, every trajectory of every run one filter of it), so that each run's own estimate is
    then served from memory, at the lockstep's cost per step. A run whose data or filter fails
    here is left to its job, which fails the same way and records it."""
    groups: dict[tuple, list[tuple[Any, Any, Any]]] = {}
    for spec in specs:
        try:
            observer = spec.build_observer()
            if observer.lockstep_key() is None:
                continue
            data = dataset_for(spec)
            observer.fit(data)
            calls = estimate_calls(data, validation_trajectory(spec))
        except Exception:  # noqa: BLE001 - its job records the failure
            continue
        for t, y, u in calls:
            key = (observer.lockstep_key(), np.shape(y)[2:], u is None)  # any lengths and grids
            groups.setdefault(key, []).append((observer, t, y, u))
    for calls in groups.values():
        if len(calls) > 1:
            try:
                with stage("evaluation"):
                    type(calls[0][0]).estimate_together(calls)
            except Exception:  # noqa: BLE001 - each run estimates alone, and records what fails
                continue


def certificates(spec: RunSpec, weights: list, data: Dataset, train_mse: float,
                 log_multipliers: list[np.ndarray] | None = None) -> dict[str, Any]:
    """The Lipschitz columns and Theorem 1's bound of a trained network."""
    with stage("certificates"):
        return _certificates(spec, weights, data, train_mse, log_multipliers)


def _certificates(spec: RunSpec, weights: list, data: Dataset, train_mse: float,
                  log_multipliers: list[np.ndarray] | None) -> dict[str, Any]:
    cert = network_certificate(spec, weights, data, log_multipliers)
    return {"lip_pon": cert.lip_pon, "lip_sdp": cert.lip_sdp, "lip_lower": cert.lip_lower,
            "lip_exact": cert.lip_exact, "lip_exact_seconds": cert.exact_seconds,
            "lip_seconds": cert.seconds, "sdp_method": cert.sdp_method,
            **bound_columns(spec, data, train_mse, cert.lip_sdp)}


def bound_columns(spec: RunSpec, data: Dataset, train_mse: float, lip: float) -> dict[str, Any]:
    """Theorem 1's bound for a map of certified constant ``lip``, with its ingredients."""
    h2 = h2_norm(spec.kkl.A, spec.kkl.B)
    lip_T = immersion_constant(spec, data)
    D = float(np.linalg.norm(data.x_train, axis=1).max())
    args = (train_mse, lip, lip_T, D, len(data.x_train), h2, spec.noise, spec.data.dt, spec.alpha, data.eps)
    bound, bound_corrected = generalization_bound(*args), generalization_bound_corrected(*args)
    return {"h2_norm": h2, "lip_T": lip_T, "lip_D": D, "lip_eps": data.eps, "bound": bound,
            "bound_corrected": bound_corrected}


def map_certificate(spec: RunSpec, observer: Any, data: Dataset, train_mse: float,
                    trajectory_mse: np.ndarray) -> dict[str, Any]:
    """The columns of an observer's own certificate (a learned map that is not a ReLU network,
    :meth:`methods.base.Observer.map_certificate`), Theorem 1's bound and the held-out bound with
    its constant; empty for an observer without one."""
    with stage("certificates"):
        cert = observer.map_certificate(data)
    if cert is None:
        return {}
    row = {cert.column: cert.upper, "lip_lower": cert.lower, **bound_columns(spec, data, train_mse, cert.upper)}
    if not spec.system.recorded:  # recordings are not independent draws
        row["bound_heldout"], _ = test_bound(spec, cert.offset, data, trajectory_mse, cert.upper, row["lip_D"])
    return row


def network_offset(observer: Any, data: Dataset) -> float:
    """||S(0)||: a ReLU network's output at z = 0."""
    from bench.training.relu_net import numpy_forward

    return float(np.linalg.norm(numpy_forward(np.zeros((1, data.z_train.shape[-1])), observer.weights)))


def test_bound(spec: RunSpec, offset: float, data: Dataset, trajectory_mse: np.ndarray, lip: float,
               D: float) -> tuple[float, int]:
    """``bound_heldout`` and how many test trajectories reached the loss range: with confidence
    1 - alpha, the expected per-trajectory test loss of the trained network (after the burn-in,
    at the test noise), truncated at the range ``loss_max``, is below the bound
    (:func:`bench.certificates.bound.heldout_bound`). The range is fixed before any test
    trajectory is drawn: D and Z are the largest ||x|| and ||z|| of the training sample, so
    ``loss_max = (D + ||S(0)|| + lip Z)^2`` bounds the loss wherever the state and the filter stay
    in the training data's balls, and a test trajectory that leaves them counts at most
    ``loss_max`` (docs/theorem1.md states what is assumed). ``D`` is the certificate's ``lip_D``,
    ``offset`` the map's ||S(0)||."""
    Z = float(np.linalg.norm(data.z_train, axis=-1).max())
    loss_max = loss_range(D, offset, lip, Z)
    losses = np.asarray(trajectory_mse, float)
    return heldout_bound(np.minimum(losses, loss_max), loss_max, spec.alpha), int(np.sum(losses > loss_max))


def estimates_table(system: Any, t: np.ndarray, y: np.ndarray, u: np.ndarray | None, x: np.ndarray,
                    x_hat: np.ndarray) -> pd.DataFrame:
    """One test trajectory as a recording ``python -m bench.estimate`` reads: ``time``, the
    output and input columns, the true states, and the run's own estimates as ``NAME_hat``
    (a recorded system's columns in its device's convention, as its recordings)."""
    T, names = len(t), system.names()
    device = system.to_recording if system.recorded else dict
    cols = {c: v for c, v in zip(system.output_names(), np.reshape(y, (T, -1)).T)}
    if u is not None:
        cols.update(zip(system.inputs, np.reshape(u, (T, -1)).T))
    cols.update(zip(names, x.T))
    hat = device(dict(zip(names, x_hat.T)))
    return pd.DataFrame({"time": t, **device(cols), **{f"{n}_hat": v for n, v in hat.items()}})


def execute(spec: RunSpec, run_dir: Path, row: dict[str, Any]) -> dict[str, Any]:
    """Data -> fit -> evaluate; a failure at any stage ends in a row whose status names it."""
    info: dict[str, Any] = {}
    stage = "data"
    cache_dir = spec.cache_dir
    try:
        data = dataset_for(spec)
        stage = "fit"
        observer = spec.build_observer()
        if data.kkl is not None:
            observer.use_filter(data.kkl)  # the data set's filter (input_mode=affine: with its learned Psi)
        cacheable = cache_dir is not None and observer.fit_cache is not None
        key = training_id(spec)
        load, save = FIT_CACHES[observer.fit_cache] if cacheable else (None, None)
        report = load(cache_dir, key, observer) if cacheable else None
        info["fit_cached"] = row["fit_cached"] = report is not None
        if report is None:
            report = observer.fit(data)
            if cacheable:
                save(cache_dir, key, observer, report)
        if report.error is not None:  # trained in a stack of a sweep, and failed there
            raise FloatingPointError(report.error)
        row.update(train_mse=report.train_mse, val_mse=report.val_mse, n_params=report.n_params,
                   fit_seconds=report.fit_seconds)
        info["history"] = report.history
        stage = "evaluate"
        network = getattr(observer, "weights", None) is not None  # a ReLU network: certificates
        # No validation samples (the filters): a validation trajectory, estimated with the test's.
        validation = validation_trajectory(spec) if row.get("val_mse") is None else None
        scores = evaluate(observer, data, generalized=network, validation=validation)
        trajectory_mse = scores.pop("trajectory_mse")
        reason = scores.pop("divergence", "")
        if "note" in scores:  # the observer's own state (a filter's covariance), not a column
            info["note"] = scores.pop("note")
        if reason:  # a result, not a failure: the row says diverged, the reason goes here
            info["divergence"] = reason
            print(f"warning: {observer.name} diverged: {reason}", file=sys.stderr)
        row.update(scores)
        if network:
            stage = "certificate"
            row.update(certificates(spec, observer.weights, data, row["train_mse"],
                                    observer.lipsdp_log_multipliers()))
            if not spec.system.recorded:  # recordings are not independent draws
                row["bound_heldout"], info["bound_heldout_truncated"] = test_bound(
                    spec, network_offset(observer, data), data, trajectory_mse, row["lip_sdp"], row["lip_D"])
        else:
            stage = "certificate"
            row.update(map_certificate(spec, observer, data, row["train_mse"], trajectory_mse))
        stage = "save"
        observer.save(run_dir)
        if spec.run.save_estimates:
            t0 = data.t_test if data.t_test.ndim == 1 else data.t_test[:1]
            u0 = None if data.u_test is None else data.u_test[:1]
            x_hat = estimate(observer, t0, data.y_test[:1], u0)[0]
            np.savez(run_dir / "estimates.npz", t=t0.reshape(-1), x=data.x_test[0], y=data.y_test[0],
                     x_hat=x_hat, k_burn=data.k_burn, **({} if u0 is None else {"u": u0[0]}))
            estimates_table(spec.system, t0.reshape(-1), data.y_test[0], None if u0 is None else u0[0],
                            data.x_test[0], x_hat).to_csv(run_dir / "estimates.csv", index=False)
        if spec.run.save_sample:
            np.savez(run_dir / "sample.npz", z=np.concatenate([data.z_train, data.z_val]),
                     x=np.concatenate([data.x_train, data.x_val]))
    except Exception as exc:  # a failure midway is recorded, never lost
        row["status"] = f"failed:{stage}"
        info["error"] = f"{type(exc).__name__}: {exc}"
        info["traceback"] = traceback.format_exc()
        print(f"[{row['status']}] {info['error']}", file=sys.stderr)
    for key, where in (("train_mse", "fit"), ("val_mse", "fit"), ("test_rmse", "evaluate")):
        v = row.get(key)
        if v is not None and not math.isfinite(v) and row["status"] == "ok":  # the stage that made it
            row["status"] = f"failed:{where}"
            info["error"] = f"{key} = {v}: not finite"
    metrics = {**row, "config": spec.resolved(), **info}
    (run_dir / "metrics.json").write_text(json.dumps(metrics, indent=1, default=str))
    return row
