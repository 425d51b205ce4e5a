"""The shipped copy of the experimental double pendulum recording (Kaheman et al. 2022): the
files are the originals (their hashes), under their licence, with the documented columns, and
the 26 pieces form one continuous 1 kHz recording."""

from __future__ import annotations

import hashlib

import numpy as np
import pandas as pd

from tests.conftest import ROOT

DATA = ROOT / "systems" / "recordings" / "double_pendulum"


def test_the_pieces_are_the_originals_and_one_continuous_recording() -> None:
    sums = dict(line.split()[::-1] for line in (DATA / "SHA256SUMS").read_text().splitlines())
    pieces = sorted(DATA.glob("piece*.csv.gz"))
    assert len(pieces) == 26 and (DATA / "LICENSE").read_text().startswith("MIT License")
    assert "arXiv:2205.06231" in (DATA / "SOURCE.md").read_text()
    end = None
    for path in pieces:
        assert hashlib.sha256(path.read_bytes()).hexdigest() == sums[path.name], path.name
        df = pd.read_csv(path)
        assert list(df.columns) == ["time", "phi1", "phi2", "dphi1", "dphi2"]
        t = df.time.to_numpy()
        assert np.allclose(np.diff(t), 0.001, atol=1e-6) and np.isfinite(df.to_numpy()).all()
        if end is not None:
            assert abs(t[0] - end - 0.001) < 1e-6, path.name  # 1 ms after the last piece's end
        end = t[-1]
    assert 69.0 < end < 69.5
