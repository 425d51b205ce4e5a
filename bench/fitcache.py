"""A disk cache of trained networks, keyed by what defines a training (the run's identity less
its test environment), so that runs differing only in ``test_noise`` train once, a batched
sweep can train ahead for every process, and a killed sweep keeps what it trained."""

from __future__ import annotations

import json
import os
from collections.abc import Callable
from dataclasses import asdict
from pathlib import Path

import torch

from bench.lipschitz import Certificate
from methods.base import FitReport, NeuralKKLObserver


def _write_atomically(path: Path, write: Callable[[Path], object]) -> None:
    """``write(tmp)`` to a temporary name beside ``path``, then rename: a reader (or a job killed
    midway) never sees a torn file."""
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    write(tmp)
    os.replace(tmp, path)


def fit_path(cache_dir: Path, key: str) -> Path:
    return cache_dir / f"fit-{key}.pt"


def save_fit(cache_dir: Path, key: str, observer: NeuralKKLObserver, report: FitReport) -> None:
    blob = {"weights": observer.weights, "state": observer.state, "report": asdict(report)}
    _write_atomically(fit_path(cache_dir, key), lambda tmp: torch.save(blob, tmp))


def load_fit(cache_dir: Path, key: str, observer: NeuralKKLObserver) -> FitReport | None:
    path = fit_path(cache_dir, key)
    if not path.exists():
        return None
    try:
        blob = torch.load(path, weights_only=False)
    except Exception:  # a torn or foreign file: train again
        return None
    observer.weights = blob["weights"]
    observer.state = blob["state"]
    return FitReport(**blob["report"])


def _cert_path(cache_dir: Path, key: str) -> Path:
    return cache_dir / f"cert-{key}.json"


def save_certificate(cache_dir: Path, key: str, cert: Certificate) -> None:
    """Keep a trained network's certificate (computed and verified by ``certify``) beside its
    fit: the runs that share the training (other test noises) report it without re-solving."""
    _write_atomically(_cert_path(cache_dir, key), lambda tmp: tmp.write_text(json.dumps(asdict(cert))))


def load_certificate(cache_dir: Path, key: str) -> Certificate | None:
    path = _cert_path(cache_dir, key)
    if not path.exists():
        return None
    try:
        return Certificate(**json.loads(path.read_text()))
    except (OSError, ValueError, TypeError):  # torn or foreign: certify again
        return None
