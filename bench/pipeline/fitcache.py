"""A disk cache of trained networks and of their certificates.

A fit is keyed by its training identity (``bench.config.identity.training_id``: the run's identity
less its test environment, with the sources of the system, the data pipeline and the method), so
that runs differing only in ``test_noise`` train once, a batched sweep can train ahead for every
process, and a killed sweep keeps what it trained. A certificate is keyed by the weights' bytes
(``bench.store.identity.certificate_key``), lip_T by its training set's bytes.

Nothing is believed unchecked. An entry whose archive declares more than :data:`MAX_FIT_BYTES`
unpacked is not opened. Entries are read without pickle (``torch.load`` with
``weights_only=True``, JSON): a cache directory shared by others cannot run code here. Every
entry carries a seal of its content (:mod:`bench.store.seal`), checked on read; a fit must also
have the run's architecture (n_z inputs, the method's hidden widths, one output per state) and
finite weights and losses; a certificate's upper bound is proven again from its stored
multipliers (:func:`bench.certificates.lipsdp.verify_certificate`, the check a fresh
certificate passes). An entry that fails any of this is recomputed (and overwritten).
"""

from __future__ import annotations

import json
import math
import os
from collections.abc import Callable
from dataclasses import asdict
from pathlib import Path

import numpy as np

from bench.certificates.lipsdp import Certificate, verify_certificate
from bench.store.archive import unpacked_bytes
from bench.store.seal import seal, sealed
from methods.base import FitReport, NeuralKKLObserver


def write_atomically(path: Path, write: Callable[[Path], object]) -> None:
    """``write(tmp)`` to a temporary name beside ``path``, then rename: a reader (or a job killed
    midway) never sees a torn file."""
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    write(tmp)
    os.replace(tmp, path)


# The most a cached fit unpacks to (a network's or a decoder's weights take kilobytes): an entry
# declaring more is not read, but trained again.
MAX_FIT_BYTES = 64 * 2**20


def _loadable(path: Path) -> bool:
    size = unpacked_bytes(path)
    return size is not None and size <= MAX_FIT_BYTES


def fit_path(cache_dir: Path, key: str) -> Path:
    return cache_dir / f"fit-{key}.pt"


def save_fit(cache_dir: Path, key: str, observer: NeuralKKLObserver, report: FitReport) -> None:
    assert observer.weights is not None
    import torch  # (here: a sweep's configs are checked before torch is imported)

    blob = {"weights": [[torch.from_numpy(W), torch.from_numpy(b)] for W, b in observer.weights],
            "state": observer.state, "report": asdict(report)}
    blob["seal"] = seal(*_fit_parts(key, observer.weights, observer.state, blob["report"]))
    write_atomically(fit_path(cache_dir, key), lambda tmp: torch.save(blob, tmp))


def _fit_parts(key: str, weights: list, state: dict, report: dict) -> list[bytes | str]:
    """What a fit's seal covers: its key, report, weights and state (tensors or arrays alike)."""
    parts: list[bytes | str] = [key, json.dumps(report, sort_keys=True, default=str)]
    parts += [np.ascontiguousarray(a, dtype=np.float64).tobytes() for layer in weights for a in layer]
    parts += [f"{k}:{np.asarray(v).tobytes().hex()}" for k, v in sorted(state.items())]
    return parts


def load_fit(cache_dir: Path, key: str, observer: NeuralKKLObserver) -> FitReport | None:
    path = fit_path(cache_dir, key)
    if not path.exists() or not _loadable(path):
        return None
    try:
        import torch

        blob = torch.load(path, weights_only=True)  # no pickle: tensors, numbers, lists, dicts
        weights = [(W.numpy().copy(), b.numpy().copy()) for W, b in blob["weights"]]
        state = dict(blob["state"])
        report = FitReport(**blob["report"])
        if not sealed(blob.get("seal"), *_fit_parts(key, weights, state, blob["report"])):
            return None
    except Exception:  # a torn, foreign or unsafe file: train again
        return None
    widths = [weights[0][0].shape[1], *(W.shape[0] for W, _ in weights)]
    if widths != [observer.kkl.n_z, *observer.hidden, observer.system.n]:
        return None  # another architecture under this key: train again
    numbers = [v for v in (report.train_mse, report.val_mse) if v is not None]
    if not all(np.isfinite(W).all() and np.isfinite(b).all() for W, b in weights) or \
            (report.error is None and not all(map(math.isfinite, numbers))):
        return None
    observer.weights, observer.state = weights, state
    return report


def _hyper_path(cache_dir: Path, key: str) -> Path:
    return cache_dir / f"fit-hyper-{key}.pt"


def _hyper_parts(key: str, state: dict, scales: dict, report: dict) -> list[bytes | str]:
    """What a HyperKKL decoder's seal covers: its key, report, parameters and scales."""
    parts: list[bytes | str] = [key, json.dumps(report, sort_keys=True, default=str)]
    for group in (state, scales):
        parts += [f"{k}:{np.asarray(v).tobytes().hex()}" for k, v in sorted(group.items())]
    return parts


def save_hyper_fit(cache_dir: Path, key: str, observer: object, report: FitReport) -> None:
    """Keep a trained HyperKKL decoder (``kkl.input_mode=hyper``), sealed like a network's fit."""
    import torch

    state = {k: v.detach().clone() for k, v in observer.model.state_dict().items()}  # type: ignore[attr-defined]
    scales = {k: torch.as_tensor(v) for k, v in observer.scales.items()}  # type: ignore[attr-defined]
    blob = {"state": state, "scales": scales, "report": asdict(report)}
    blob["seal"] = seal(*_hyper_parts(key, {k: v.numpy() for k, v in state.items()},
                                      {k: v.numpy() for k, v in scales.items()}, blob["report"]))
    write_atomically(_hyper_path(cache_dir, key), lambda tmp: torch.save(blob, tmp))


def load_hyper_fit(cache_dir: Path, key: str, observer: object) -> FitReport | None:
    """A HyperKKL decoder trained before, if its entry is sealed, loads into this run's decoder
    (the same shapes) and holds finite numbers; else None (train again)."""
    path = _hyper_path(cache_dir, key)
    if not path.exists() or not _loadable(path):
        return None
    try:
        import torch

        blob = torch.load(path, weights_only=True)
        state, scales, report = dict(blob["state"]), dict(blob["scales"]), FitReport(**blob["report"])
        if not sealed(blob.get("seal"), *_hyper_parts(key, {k: v.numpy() for k, v in state.items()},
                                                       {k: v.numpy() for k, v in scales.items()}, blob["report"])):
            return None
        if not all(torch.isfinite(v).all() for v in (*state.values(), *scales.values())):
            return None
        model = observer._build()  # type: ignore[attr-defined]
        model.load_state_dict(state)  # another architecture under this key raises: train again
    except Exception:  # a torn, foreign or unsafe file: train again
        return None
    observer.model, observer.scales = model, {k: v.numpy() for k, v in scales.items()}  # type: ignore[attr-defined]
    return report


def _cert_path(cache_dir: Path, key: str) -> Path:
    return cache_dir / f"cert-{key}.json"


def save_certificate(cache_dir: Path, key: str, cert: Certificate) -> None:
    """Keep a network's certificate (computed and verified by ``certify``): the runs that share
    the network (other test noises) report it without re-solving."""
    fields = asdict(cert)
    entry = {"certificate": fields, "seal": seal(key, json.dumps(fields, sort_keys=True))}
    write_atomically(_cert_path(cache_dir, key), lambda tmp: tmp.write_text(json.dumps(entry)))


def load_certificate(cache_dir: Path, key: str, weights: list) -> Certificate | None:
    """The cached certificate of ``weights``, if it is sealed and its upper bound is proven
    again from its stored multipliers; else None (certify again)."""
    path = _cert_path(cache_dir, key)
    if not path.exists():
        return None
    try:
        entry = json.loads(path.read_text())
        fields = entry["certificate"]
        if not sealed(entry.get("seal"), key, json.dumps(fields, sort_keys=True)):
            return None
        cert = Certificate(**fields)
    except (OSError, ValueError, TypeError, KeyError, AttributeError):  # torn or foreign: certify again
        return None
    return cert if verify_certificate(weights, cert) else None


def _lip_t_path(cache_dir: Path, key: str) -> Path:
    return cache_dir / f"lipT-{key}.json"


def save_immersion(cache_dir: Path, key: str, value: float) -> None:
    """Keep lip_T of a training set (keyed by its samples' bytes): every run on it reads it back."""
    entry = {"lip_T": value, "seal": seal(key, repr(float(value)))}
    write_atomically(_lip_t_path(cache_dir, key), lambda tmp: tmp.write_text(json.dumps(entry)))


def load_immersion(cache_dir: Path, key: str) -> float | None:
    path = _lip_t_path(cache_dir, key)
    if not path.exists():
        return None
    try:
        entry = json.loads(path.read_text())
        value = float(entry["lip_T"])
    except (OSError, ValueError, TypeError, KeyError):  # torn or foreign: compute again
        return None
    return value if sealed(entry.get("seal"), key, repr(value)) and value >= 0 else None


# An observer's ``fit_cache`` kind -> how its fit is read back and kept.
FIT_CACHES: dict[str, tuple[Callable[..., FitReport | None], Callable[..., None]]] = {
    "network": (load_fit, save_fit),
    "hyper": (load_hyper_fit, save_hyper_fit),
}
