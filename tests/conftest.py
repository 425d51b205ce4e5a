"""Shared fixtures: short trajectories and few epochs keep the suite fast; defaults stay the paper's."""

from __future__ import annotations

import os
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
os.environ.setdefault("HYDRA_FULL_ERROR", "0")

# Overrides of a fast run (the defaults remain the paper's).
FAST = [
    "data.t_end=60", "data.m=400", "data.n_test=2", "data.t_test=40", "train.epochs=4",
]


@pytest.fixture
def fast_overrides(tmp_path: Path) -> list[str]:
    return [*FAST, f"results_dir={tmp_path / 'res'}"]


@pytest.fixture
def run_cli(monkeypatch: pytest.MonkeyPatch, tmp_path: Path):
    """Run ``python -m bench.run ARGS`` in-process; returns the exit code (0 when it returns)."""
    from bench.commands.run import cli

    calls = [0]

    def _run(*args: str) -> int:
        calls[0] += 1
        argv = ["bench.run", *args, f"hydra.run.dir={tmp_path / f'hydra-run-{calls[0]}'}",
                f"hydra.sweep.dir={tmp_path / f'hydra-sweep-{calls[0]}'}"]
        monkeypatch.setattr(sys, "argv", argv)
        try:
            cli()
        except SystemExit as exc:
            return int(exc.code or 0)
        return 0

    return _run
