"""Where the suite's shipped files are: its Hydra configs (the ``conf`` package)."""

from __future__ import annotations

import importlib.util
from pathlib import Path


def conf_dir() -> Path:
    """The suite's ``conf`` package, where it is installed (a wheel, an editable install or a
    checkout on the path)."""
    spec = importlib.util.find_spec("conf")
    if spec is not None and spec.origin and Path(spec.origin).name == "__init__.py":
        return Path(spec.origin).resolve().parent
    return Path(__file__).resolve().parents[2] / "conf"
