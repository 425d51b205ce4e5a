"""The documentation site as built: no artefacts of how it is made on its pages."""

from __future__ import annotations

import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

from tests.conftest import ROOT


@pytest.mark.slow
def test_the_site_shows_what_the_docstrings_mean_and_nothing_of_its_build(tmp_path: Path) -> None:
    """The API page renders the docstrings' cross-references as code (no raw ``:meth:``), the
    build's hook is not published, and the home page names every study."""
    site = tmp_path / "site"
    out = subprocess.run([sys.executable, "-m", "mkdocs", "build", "--strict", "-q", "-d", str(site)], cwd=ROOT,
                         capture_output=True, text=True, timeout=600, env={**os.environ, "NO_MKDOCS_2_WARNING": "1"})
    assert out.returncode == 0, out.stderr[-3000:]
    api = (site / "api" / "index.html").read_text()
    assert "<code>" in api and not re.search(r":(meth|func|class|data|mod|attr):", api)
    assert not list(site.rglob("hooks.py"))
    home = (site / "index.html").read_text()
    for study in ("paper", "qube", "pendulum", "designs", "inputs"):
        assert f"studies/{study}/" in home, study
