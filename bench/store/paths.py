"""Where the suite's shipped files are (its Hydra configs, the ``conf`` package), and whether a
folder can be written."""

from __future__ import annotations

import importlib.util
import tempfile
from pathlib import Path


def conf_dir() -> Path:
    """The suite's ``conf`` package, where it is installed (a wheel, an editable install or a
    checkout on the path)."""
    spec = importlib.util.find_spec("conf")
    if spec is not None and spec.origin and Path(spec.origin).name == "__init__.py":
        return Path(spec.origin).resolve().parent
    return Path(__file__).resolve().parents[2] / "conf"


def ensure_writable_folder(path: Path | str) -> None:
    """Create ``path`` (with its parents) and check that a file can be made in it, by making one
    with a unique name (parallel jobs must not remove each other's probe); raises ``OSError``."""
    Path(path).mkdir(parents=True, exist_ok=True)
    with tempfile.NamedTemporaryFile(dir=path, prefix=".write-probe-"):
        pass
