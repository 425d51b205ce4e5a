"""The code version written into every row, for the reader: ``<package version>+g<commit>``.
A run's identity does not use it (``bench.store.identity`` hashes the source itself)."""

from __future__ import annotations

import functools
import subprocess
from pathlib import Path

from bench import __version__


@functools.cache
def code_version() -> str:
    """``<package version>+g<git commit>`` in a git checkout, else the package version."""
    root = Path(__file__).resolve().parents[2]
    try:
        out = subprocess.run(["git", "rev-parse", "--short=10", "HEAD"], cwd=root,
                             capture_output=True, text=True, timeout=5)
    except (OSError, subprocess.SubprocessError):
        return __version__
    sha = out.stdout.strip()
    return f"{__version__}+g{sha}" if out.returncode == 0 and sha else __version__
