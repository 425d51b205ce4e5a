"""A run's identity covers the code that computes its numbers, and nothing else: edits of help
texts, messages, reports, studies, figures, the browser or a command move no run id, training
id or certificate key; edits of a system's f, the KKL filter, the data pipeline, an observer's
forward or training, the certificate or the metrics move them.

Each case edits a copy of the suite's packages and computes the ids of a wm, an mlp and an ekf
run (the default Lorenz config), and of an mlp run with a learned input gain, in a fresh
interpreter that imports the copy.
"""

from __future__ import annotations

import json
import os
import re
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ("bench", "methods", "systems", "conf")

IDS = """
import json, warnings
warnings.simplefilter("ignore")
from hydra import compose, initialize_config_module
import bench.config.schema
from bench.config.spec import resolve
from bench.config.identity import run_id, training_id
from bench.store.identity import CERTIFICATE_MODULES, source_hash
import bench
out = {"where": bench.__file__, "certificate": source_hash(CERTIFICATE_MODULES)}
RUNS = {"wm": ["method=wm"], "mlp": ["method=mlp"], "ekf": ["method=ekf"],
        "affine": ["method=mlp", "system=vanderpol", "input=multisine", "kkl.input_mode=affine"]}
with initialize_config_module("conf", version_base=None):
    for name, overrides in RUNS.items():
        spec = resolve(compose("config", overrides=overrides))
        out[name] = run_id(spec)
        out[name + "_training"] = training_id(spec) if spec.trains else None
print(json.dumps(out))
"""


def _copy(tmp_path: Path, name: str) -> Path:
    root = tmp_path / name
    for pkg in PACKAGES:
        shutil.copytree(ROOT / pkg, root / pkg, ignore=shutil.ignore_patterns("__pycache__", "recordings"))
    return root


def _ids(root: Path, cache: Path) -> dict:
    env = {**os.environ, "PYTHONPATH": str(root), "XDG_CACHE_HOME": str(cache)}
    out = subprocess.run([sys.executable, "-c", IDS], cwd=root, env=env, capture_output=True, text=True,
                         timeout=300)
    assert out.returncode == 0, out.stderr[-3000:]
    ids = json.loads(out.stdout.strip().splitlines()[-1])
    assert Path(ids.pop("where")).resolve().is_relative_to(root.resolve())  # the copy ran, not the checkout
    return ids


def _edit(root: Path, path: str, pattern: str, replacement: str) -> None:
    """Replace the first match of ``pattern`` in ``path`` (the test fails if there is none)."""
    file = root / path
    text = file.read_text()
    new, n = re.subn(pattern, replacement, text, count=1)
    assert n == 1, f"{path}: no match for {pattern!r}"
    file.write_text(new)


def _append(root: Path, path: str) -> None:
    """A change of the code a module runs: one more module-level assignment."""
    file = root / path
    file.write_text(file.read_text() + "\n_identity_probe = 1.0\n")


# Edits that change no number: help texts, messages (raise, warn, print, assert) in numeric
# modules too, reports, studies, figures, the browser, the commands and the table's code.
TEXT_EDITS = [
    ("bench/commands/lipschitz.py", r'"Lipschitz certificates of', '"The Lipschitz certificates of'),
    ("methods/hyper.py", r'raise (\w+)\(f?"', r'raise \1("edited: " f"'),
    ("bench/data/kkl.py", r'raise (\w+)\(f?"', r'raise \1("edited: " f"'),
    ("bench/pipeline/execute.py", r'print\(f"', 'print("edited: " f"'),
    ("bench/data/kkl.py", r'warnings\.warn\(\s*f?"', 'warnings.warn("edited: " f"'),
    ("bench/studies/report.py", r'"""', '"""Edited. '),
    ("bench/studies/paper.py", r"\ndef collect\(", "\ndef _edited() -> None:\n    pass\n\n\ndef collect("),
    ("bench/studies/plot.py", r"\ndef band\(", "\ndef _edited() -> None:\n    pass\n\n\ndef band("),
    ("bench/studies/browse.py", r"\ndef write_site\(", "\ndef _edited() -> None:\n    pass\n\n\ndef write_site("),
    ("bench/commands/paper.py", r'"Reproduce the paper', '"Reproduce the paper, '),
    ("bench/cli.py", r'"one run, or a sweep', '"one run or a sweep'),
    ("bench/commands/run.py", r"\ndef summary\(", "\ndef _edited() -> None:\n    pass\n\n\ndef summary("),
    ("bench/store/results.py", r"\ndef best_per_method\(", "\ndef _edited() -> None:\n    pass\n\n\ndef best_per_method("),
    ("bench/config/reference.py", r"\ndef page\(", "\ndef _edited() -> None:\n    pass\n\n\ndef page("),
]

# Edits of numeric code -> the runs whose ids must move.
ALL = ("wm", "mlp", "ekf", "affine")
NUMERIC_EDITS = {
    "systems/lorenz.py": ("wm", "mlp", "ekf"),  # the system's f
    "systems/vanderpol.py": ("affine",),
    "bench/data/kkl.py": ALL,  # the KKL filter
    "bench/data/datasets.py": ALL,  # the data pipeline
    "bench/data/simulate.py": ALL,
    "bench/data/input_gain.py": ("affine",),  # the input gain Psi
    "methods/lbdn.py": ("wm",),  # wm's forward
    "methods/mlp_stack.py": ("mlp", "affine"),
    "methods/ekf.py": ("ekf",),
    "bench/training/train.py": ("wm", "mlp", "affine"),  # the training
    "bench/certificates/lipsdp.py": ("wm", "mlp", "affine", "certificate"),  # the certificate
    "bench/pipeline/metrics.py": ALL,  # the metrics
}


@pytest.fixture(scope="module")
def baseline(tmp_path_factory: pytest.TempPathFactory) -> tuple[dict, Path]:
    tmp = tmp_path_factory.mktemp("identity")
    cache = tmp / "cache"
    return _ids(_copy(tmp, "base"), cache), cache


def test_help_texts_messages_studies_and_commands_move_no_id(tmp_path: Path, baseline: tuple[dict, Path]) -> None:
    ids, cache = baseline
    root = _copy(tmp_path, "text")
    for path, pattern, replacement in TEXT_EDITS:
        _edit(root, path, pattern, replacement)
    assert _ids(root, cache) == ids


@pytest.mark.parametrize("path", ["systems/lorenz.py", "methods/lbdn.py"])
def test_numeric_edits_move_the_ids_of_the_runs_that_execute_them(path: str, tmp_path: Path,
                                                                   baseline: tuple[dict, Path]) -> None:
    _check_numeric(path, tmp_path, baseline)


@pytest.mark.slow
@pytest.mark.parametrize("path", [p for p in NUMERIC_EDITS if p not in ("systems/lorenz.py", "methods/lbdn.py")])
def test_every_numeric_stage_is_in_the_identity(path: str, tmp_path: Path, baseline: tuple[dict, Path]) -> None:
    _check_numeric(path, tmp_path, baseline)


def _check_numeric(path: str, tmp_path: Path, baseline: tuple[dict, Path]) -> None:
    ids, cache = baseline
    root = _copy(tmp_path, "numeric")
    _append(root, path)
    new = _ids(root, cache)
    moved = NUMERIC_EDITS[path]
    for run in ALL:
        if run in moved:
            assert new[run] != ids[run], f"{path}: the {run} run's id did not move"
            if ids[run + "_training"] is not None and path not in ("bench/certificates/lipsdp.py",
                                                                    "bench/pipeline/metrics.py"):
                assert new[run + "_training"] != ids[run + "_training"], f"{path}: {run}'s training id"
        else:
            assert new[run] == ids[run], f"{path}: the {run} run's id moved"
    assert (new["certificate"] != ids["certificate"]) == ("certificate" in moved)
