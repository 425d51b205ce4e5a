"""Nothing is believed from a cache unchecked: a certificate, a fit or a trajectory entry that
was edited (or written by someone else) is recomputed, and the run's row is the same as a run
without the cache."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from bench.store.results import load
from tests.conftest import FAST

RUN = [*FAST, "lipschitz.exact=false"]


def _reference(run_cli, tmp_path: Path) -> tuple[Path, dict]:
    res = tmp_path / "res"
    assert run_cli(*RUN, f"results_dir={res}") == 0
    row = load(res).iloc[0]
    return res, row


def _rerun(run_cli, res: Path):  # noqa: ANN202
    assert run_cli(*RUN, f"results_dir={res}", "force=true") == 0
    return load(res).iloc[0]


@pytest.mark.slow
def test_poisoned_entries_are_recomputed(run_cli, tmp_path: Path) -> None:
    """A certificate claiming lip_sdp = 0.001 (below the lower bound), a fit whose report says
    train_mse = 1e-9, a zero-filled trajectory: each is refused and recomputed; the row is the
    row of the first run."""
    res, first = _reference(run_cli, tmp_path)
    cache = res / ".cache"
    cert = next(cache.glob("cert-*.json"))
    entry = json.loads(cert.read_text())
    entry["certificate"]["lip_sdp"] = 0.001
    cert.write_text(json.dumps(entry))
    again = _rerun(run_cli, res)
    assert again.lip_sdp == first.lip_sdp and again.lip_sdp >= again.lip_lower

    import torch

    fit = next(cache.glob("fit-*.pt"))
    blob = torch.load(fit, weights_only=True)
    blob["report"]["train_mse"] = 1e-9
    torch.save(blob, fit)
    again = _rerun(run_cli, res)
    assert again.train_mse == first.train_mse

    for traj in cache.glob("traj-*.npz"):
        with np.load(traj) as f:
            np.savez(traj, x=np.zeros_like(f["x"]), seal=f["seal"])
    again = _rerun(run_cli, res)
    assert again.test_rmse == first.test_rmse and again.train_mse == first.train_mse


def test_a_certificate_is_proven_again_from_its_multipliers() -> None:
    """verify_certificate accepts the certificate certify made and refuses it with a smaller
    bound, with multipliers changed, or with a lower bound above the upper one."""
    from dataclasses import replace

    from bench.certificates.lipsdp import certify, verify_certificate

    rng = np.random.default_rng(0)
    weights = [(rng.standard_normal((8, 4)), rng.standard_normal(8)), (rng.standard_normal((8, 8)), rng.standard_normal(8)),
               (rng.standard_normal((3, 8)), rng.standard_normal(3))]
    cert = certify(weights, rng.standard_normal((64, 4)))
    assert cert.proof is not None and verify_certificate(weights, cert)
    assert not verify_certificate(weights, replace(cert, lip_sdp=cert.lip_sdp * 0.9))
    assert not verify_certificate(weights, replace(cert, lip_lower=cert.lip_sdp * 2))
    bad = {**cert.proof, "lams": [[0.0] * len(lam) for lam in cert.proof["lams"]]}
    assert not verify_certificate(weights, replace(cert, proof=bad))
    other = [(W * 2, b) for W, b in weights]
    assert not verify_certificate(other, cert)


def test_a_trajectory_entry_is_used_only_if_sealed_and_consistent(tmp_path: Path, monkeypatch) -> None:
    from bench.data import simulate as sim
    from systems.lorenz import Lorenz

    monkeypatch.setattr(sim, "CACHE_DIR", tmp_path)
    system = Lorenz()
    x0 = np.array([[1.0, 1.0, 1.0]])
    t = sim.time_grid(1.0, 0.01)
    x = sim.simulate(system, x0, t)
    sim._MEMORY.clear()
    path = next(tmp_path.glob("traj-*.npz"))
    key = path.stem[len("traj-"):]
    assert sim._read_entry(path, key, x0, len(t)) is not None
    with np.load(path) as f:
        tag = f["seal"]
    np.savez(path, x=x * 1.01, seal=tag)  # edited, old seal
    assert sim._read_entry(path, key, x0, len(t)) is None
    again = sim.simulate(system, x0, t)  # recomputed, and written again
    np.testing.assert_array_equal(again, x)
    sim._MEMORY.clear()
    assert sim._read_entry(path, key, x0, len(t)) is not None


def test_a_cache_key_of_the_wrong_length_is_said(tmp_path) -> None:
    """A cache-key file that is not 32 bytes turns the caches off for every process: said once on
    stderr, not silently."""
    import os
    import subprocess
    import sys

    key = tmp_path / "kkl-bench" / "cache-key"
    key.parent.mkdir(parents=True)
    key.write_bytes(b"short")
    out = subprocess.run([sys.executable, "-c", "from bench.store.seal import seal; seal('x'); seal('y')"],
                         env={**os.environ, "XDG_CACHE_HOME": str(tmp_path)}, capture_output=True, text=True,
                         timeout=60)
    assert out.returncode == 0 and out.stderr.count("is not a key of 32 bytes") == 1, out.stderr
