"""A disk cache of trained networks and of their certificates.

A fit is keyed by its training identity (``bench.config.identity.training_id``: the run's identity
less its test environment, with the sources of the system, the data pipeline and the method), so
that runs differing only in ``test_noise`` train once, a batched sweep can train ahead for every
process, and a killed sweep keeps what it trained. A certificate is keyed by the weights' bytes
(``bench.store.identity.certificate_key``), lip_T by its training set's bytes. Entries are read without pickle (``torch.load`` with
``weights_only=True``, JSON): a cache directory shared by others cannot run code here, and an
entry that does not load as plain tensors and numbers is recomputed.
"""

from __future__ import annotations

import json
import os
from collections.abc import Callable
from dataclasses import asdict
from pathlib import Path

from bench.certificates.lipsdp import Certificate
from methods.base import FitReport, NeuralKKLObserver


def write_atomically(path: Path, write: Callable[[Path], object]) -> None:
    """``write(tmp)`` to a temporary name beside ``path``, then rename: a reader (or a job killed
    midway) never sees a torn file."""
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    write(tmp)
    os.replace(tmp, path)


def fit_path(cache_dir: Path, key: str) -> Path:
    return cache_dir / f"fit-{key}.pt"


def save_fit(cache_dir: Path, key: str, observer: NeuralKKLObserver, report: FitReport) -> None:
    assert observer.weights is not None
    import torch  # (here: a sweep's configs are checked before torch is imported)

    blob = {"weights": [[torch.from_numpy(W), torch.from_numpy(b)] for W, b in observer.weights],
            "state": observer.state, "report": asdict(report)}
    write_atomically(fit_path(cache_dir, key), lambda tmp: torch.save(blob, tmp))


def load_fit(cache_dir: Path, key: str, observer: NeuralKKLObserver) -> FitReport | None:
    path = fit_path(cache_dir, key)
    if not path.exists():
        return None
    try:
        import torch

        blob = torch.load(path, weights_only=True)  # no pickle: tensors, numbers, lists, dicts
        weights = [(W.numpy().copy(), b.numpy().copy()) for W, b in blob["weights"]]
        state = dict(blob["state"])
        report = FitReport(**blob["report"])
    except Exception:  # a torn, foreign or unsafe file: train again
        return None
    observer.weights, observer.state = weights, state
    return report


def _cert_path(cache_dir: Path, key: str) -> Path:
    return cache_dir / f"cert-{key}.json"


def save_certificate(cache_dir: Path, key: str, cert: Certificate) -> None:
    """Keep a network's certificate (computed and verified by ``certify``): the runs that share
    the network (other test noises) report it without re-solving."""
    write_atomically(_cert_path(cache_dir, key), lambda tmp: tmp.write_text(json.dumps(asdict(cert))))


def load_certificate(cache_dir: Path, key: str) -> Certificate | None:
    path = _cert_path(cache_dir, key)
    if not path.exists():
        return None
    try:
        return Certificate(**json.loads(path.read_text()))
    except (OSError, ValueError, TypeError):  # torn or foreign: certify again
        return None


def _lip_t_path(cache_dir: Path, key: str) -> Path:
    return cache_dir / f"lipT-{key}.json"


def save_immersion(cache_dir: Path, key: str, value: float) -> None:
    """Keep lip_T of a training set (keyed by its samples' bytes): every run on it reads it back."""
    write_atomically(_lip_t_path(cache_dir, key), lambda tmp: tmp.write_text(json.dumps({"lip_T": value})))


def load_immersion(cache_dir: Path, key: str) -> float | None:
    path = _lip_t_path(cache_dir, key)
    if not path.exists():
        return None
    try:
        return float(json.loads(path.read_text())["lip_T"])
    except (OSError, ValueError, TypeError, KeyError):  # torn or foreign: compute again
        return None
