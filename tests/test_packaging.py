"""The suite installed from a wheel, outside the checkout: its configs found, its run ids tied to
the installed code, and the ``kkl-bench`` console script."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import sysconfig
from pathlib import Path

import pytest

from bench.store.results import load
from tests.conftest import ROOT

SMOKE = ["+experiment=smoke", "train.epochs=2", "lipschitz.exact=false", "seed=0", "results_dir=res"]


def _build_wheel(src: Path, out: Path) -> Path:
    subprocess.run([sys.executable, "-m", "pip", "wheel", "-q", "--no-deps", "--no-build-isolation",
                    "-w", str(out), str(src)], check=True, capture_output=True, timeout=300)
    (wheel,) = out.glob("kkl_bench-*.whl")
    return wheel


@pytest.mark.slow
def test_a_wheel_outside_the_checkout_runs_and_hashes_its_own_code(tmp_path: Path) -> None:
    """Install from a wheel into a fresh virtual environment, run from an empty folder, edit the
    Lorenz system's ``f`` in the source, rebuild and reinstall: a new run id and new numbers."""
    src = tmp_path / "src"
    shutil.copytree(ROOT, src, ignore=shutil.ignore_patterns(".git", "results", "outputs", "docs", "__pycache__",
                                                           "*.egg-info", "build", "dist", ".ruff_cache"))
    venv = tmp_path / "venv"
    subprocess.run([sys.executable, "-m", "venv", str(venv)], check=True, timeout=120)
    python = str(venv / "bin" / "python")
    # The dependencies are this interpreter's (a virtual environment's own, not its base's, as
    # --system-site-packages would give): its site-packages as a plain path entry, so that none of
    # its .pth files runs (this checkout's editable install among them).
    inner = subprocess.run([python, "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])"],
                           capture_output=True, text=True, check=True).stdout.strip()
    outer = dict.fromkeys(sysconfig.get_paths()[k] for k in ("purelib", "platlib"))
    Path(inner, "outer-dependencies.pth").write_text("".join(f"{p}\n" for p in outer))
    env = {**os.environ, "XDG_CACHE_HOME": str(tmp_path / "cache"), "PYTHONPATH": ""}
    work = tmp_path / "work"
    work.mkdir()

    def install_and_run(dist: str) -> dict:
        wheel = _build_wheel(src, tmp_path / dist)
        subprocess.run([python, "-m", "pip", "install", "-q", "--no-deps", "--force-reinstall", str(wheel)],
                       check=True, capture_output=True, timeout=300, env=env)
        where = subprocess.run([python, "-c", "import bench, conf, bench.config.registry as r; print(bench.__file__, r.CONF_DIR)"],
                               cwd=work, capture_output=True, text=True, env=env, check=True).stdout.split()
        assert all(str(venv) in p for p in where), where  # the wheel's code and configs, not the checkout's
        out = subprocess.run([str(venv / "bin" / "kkl-bench"), "run", *SMOKE], cwd=work, capture_output=True,
                             text=True, timeout=600, env=env)
        assert out.returncode == 0, out.stderr
        return load(work / "res").iloc[-1].to_dict()

    first = install_and_run("dist1")
    assert not (src / "results").exists() and (work / "res" / "runs.csv").exists()
    lorenz = src / "systems" / "lorenz.py"
    text = lorenz.read_text()
    assert "self.sigma * (" in text
    lorenz.write_text(text.replace("self.sigma * (", "1.25 * self.sigma * (", 1))
    second = install_and_run("dist2")
    assert second["run_id"] != first["run_id"] and second["source_hash"] != first["source_hash"]
    assert second["test_rmse"] != first["test_rmse"]
