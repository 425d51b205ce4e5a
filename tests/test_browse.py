"""The results browser in a real headless Chromium (Debian's chromium and chromium-driver,
driven by Selenium): the page loads without console errors, the table shows every run, a
filter narrows it to the right count, the plots have their traces; a screenshot is kept."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from bench.store.results import load
from tests.conftest import FAST, ROOT

CHROMIUM, DRIVER = shutil.which("chromium"), shutil.which("chromedriver")
needs_browser = pytest.mark.skipif(not (CHROMIUM and DRIVER), reason="chromium and chromium-driver not installed")


def _artifacts(tmp_path: Path) -> Path:
    """Where screenshots go: $KKL_TEST_ARTIFACTS (CI keeps it), else the test's folder."""
    out = Path(os.environ.get("KKL_TEST_ARTIFACTS") or tmp_path)
    out.mkdir(parents=True, exist_ok=True)
    return out


@pytest.fixture(scope="module")
def browser():  # noqa: ANN201
    from selenium import webdriver
    from selenium.webdriver.chrome.service import Service

    options = webdriver.ChromeOptions()
    options.binary_location = CHROMIUM
    for arg in ("--headless=new", "--no-sandbox", "--disable-dev-shm-usage", "--window-size=1400,1000",
                "--allow-file-access-from-files"):
        options.add_argument(arg)
    options.set_capability("goog:loggingPrefs", {"browser": "ALL"})
    driver = webdriver.Chrome(service=Service(executable_path=DRIVER), options=options)
    yield driver
    driver.quit()


@pytest.fixture(scope="module")
def own_sweep(tmp_path_factory) -> Path:
    """A user's own small sweep: wm and mlp at two gammas, two seeds, estimates saved."""
    res = tmp_path_factory.mktemp("sweep") / "res"
    cmd = [sys.executable, "-m", "bench.run", "-m", "hydra/launcher=batched", "method=wm,mlp", "gamma=3,30",
           "seed=0,1", *FAST, "save_estimates=true", "lipschitz.exact=false", f"results_dir={res}",
           f"hydra.sweep.dir={res.parent / 'sweep'}"]
    out = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True, timeout=600)
    assert out.returncode == 0, out.stderr[-2000:]
    return res


def _open(browser, page: Path) -> None:  # noqa: ANN001
    from selenium.webdriver.support.ui import WebDriverWait

    browser.get(page.resolve().as_uri())
    browser.get_log("browser")  # (what an earlier page logged)
    browser.get(page.resolve().as_uri())
    if page.name != "index.html":  # the table's data unpacked and drawn
        WebDriverWait(browser, 30).until(lambda b: b.execute_script(
            "const c = document.getElementById('count'); return c && c.textContent.length > 0"))


def _severe(browser) -> list:  # noqa: ANN001
    return [e for e in browser.get_log("browser") if e.get("level") == "SEVERE"]


def _count(browser) -> int:  # noqa: ANN001
    return len(browser.find_elements("css selector", "#runs tbody tr"))


@pytest.mark.slow
@needs_browser
@pytest.mark.parametrize("which", ["own sweep", "results/paper"])
def test_the_browser_opens_filters_and_plots(browser, own_sweep, tmp_path, which) -> None:
    from selenium.webdriver.support.ui import Select

    from bench.commands.browse import main

    source = own_sweep if which == "own sweep" else ROOT / "results" / "paper"
    site = tmp_path / "site"
    assert main([str(source), "--out", str(site)]) == 0
    df = load(source)
    page = next(p for p in site.glob("*.html") if p.name not in ("index.html", "run.html"))
    _open(browser, page)
    assert not _severe(browser), _severe(browser)
    assert _count(browser) == len(df)
    method = "wm"
    Select(browser.find_element("id", "filter-method")).select_by_value(method)
    assert _count(browser) == int((df.method == method).sum())
    assert browser.find_element("id", "count").text.startswith(f"{(df.method == method).sum()} of {len(df)}")
    traces = browser.execute_script("return document.getElementById('plot-metric').data.length")
    assert traces == 2 * _groups(df[df.method == method])  # a line and a band per method and split
    Select(browser.find_element("id", "split")).select_by_value("none")
    traces = browser.execute_script("return document.getElementById('plot-metric').data.length")
    assert traces == 2  # one method, nothing split
    Select(browser.find_element("id", "split")).select_by_value("auto")
    Select(browser.find_element("id", "filter-method")).select_by_value("")
    traces = browser.execute_script("return document.getElementById('plot-metric').data.length")
    assert traces == 2 * _groups(df)  # (mlp, filters: no gamma)
    title = browser.execute_script("return document.getElementById('plot-metric').layout.title.text")
    assert ("split by" in title) == (which != "own sweep"), title
    assert browser.execute_script("return document.getElementById('plot-lipschitz').data.length") >= 2
    if which == "own sweep":
        assert browser.execute_script("return document.getElementById('plot-estimates').data.length") == 6
    header = browser.find_elements("css selector", "#runs thead th")
    assert [h.text for h in header][:2] == ["run_id", "status"]
    column = [h.text for h in header].index("gamma")
    header[column].click()  # sorted by gamma: ascending down the column
    cells = [r.find_elements("tag name", "td")[column].text
             for r in browser.find_elements("css selector", "#runs tbody tr")]
    filled = [float(c) for c in cells if c]
    assert filled == sorted(filled) and cells[len(filled):] == [""] * (len(cells) - len(filled))  # empty last
    kind = "sweep" if which == "own sweep" else "paper"
    shot = _artifacts(tmp_path) / f"browse-{kind}-table.png"
    browser.save_screenshot(str(shot))
    assert shot.stat().st_size > 10_000
    from selenium.webdriver.support.ui import WebDriverWait

    link = browser.find_element("css selector", "#runs tbody tr td a")
    link.click()
    WebDriverWait(browser, 30).until(lambda b: b.execute_script("return document.querySelectorAll('#metrics tr').length > 0"))
    assert browser.find_element("tag name", "h1").text.startswith("run ")
    assert len(browser.find_elements("css selector", "#metrics tr")) >= 5  # its metrics
    if which == "own sweep":
        assert "system:" in browser.find_element("id", "config").text  # its run.yaml
        assert browser.execute_script("return document.getElementById('plot-loss').data.length") == 2
    else:  # its run.yaml where its folder is on this machine, else the row's columns
        assert browser.find_element("id", "note").text and "system" in browser.find_element("id", "config").text
    assert not _severe(browser), _severe(browser)
    browser.save_screenshot(str(_artifacts(tmp_path) / f"browse-{kind}-run.png"))
    browser.find_element("id", "back").click()
    WebDriverWait(browser, 30).until(lambda b: b.execute_script(
        "const c = document.getElementById('count'); return c && c.textContent.length > 0"))
    assert _count(browser) == len(df)  # back on its table
    _open(browser, site / "index.html")
    browser.save_screenshot(str(_artifacts(tmp_path) / f"browse-{kind}-index.png"))
    assert not _severe(browser)


def _groups(df) -> int:  # noqa: ANN001
    """The band plot's lines: per method and the split columns that vary among the ok rows."""
    from bench.studies.browse import SPLIT

    ok = df[df.status == "ok"]
    split = [c for c in SPLIT if c in ok and c != "gamma" and ok[c].astype(str).nunique() > 1]
    drawn = ok[ok.gamma.notna() & ok.test_rmse.notna()]
    return drawn.astype({c: str for c in split}).groupby(["method", *split]).ngroups


def test_an_empty_or_missing_table_is_one_line(tmp_path, capsys) -> None:
    from bench.commands.browse import main

    assert main([str(tmp_path / "nothing"), "--out", str(tmp_path / "site")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("error:")


def test_table_data_cannot_end_the_script_element() -> None:
    from bench.studies.browse import _json

    assert "</script>" not in _json({"run_dir": "</script><script>alert(1)</script>"})


def test_the_site_goes_only_where_the_browser_may_write(tmp_path, capsys) -> None:
    """--out onto a file, or into a folder of something else (a docs build's site/), is one line
    and leaves it alone; the browser's own folder is rewritten."""
    from bench.commands.browse import main

    source = ROOT / "results" / "qube"
    (tmp_path / "file").write_text("x")
    docs = tmp_path / "docs-site"
    docs.mkdir()
    (docs / "index.html").write_text("the docs")
    for out, message in ((tmp_path / "file", "a file"), (docs, "a folder the browser did not write")):
        assert main([str(source), "--out", str(out)]) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and message in err[0], err
    assert (tmp_path / "file").read_text() == "x" and (docs / "index.html").read_text() == "the docs"
    site = tmp_path / "site"
    assert main([str(source), "--out", str(site)]) == 0
    assert main([str(source), "--out", str(site)]) == 0


def test_the_site_runs_nothing_a_table_or_report_brings(tmp_path) -> None:
    """A report's javascript: link is dropped (an https link kept), a cell holding ``<!--<script>``
    or ``</script>`` stays text inside the page's data, and a run.yaml that is a symbolic link is
    not copied into the site."""
    import json
    import re

    from bench.store.results import append_row
    from bench.studies.browse import write_site

    res = tmp_path / "res"
    for i, method in enumerate(["<!--<script>", "wm</script><script>alert(1)</script>"]):
        append_row(res / "runs.csv", {"run_id": f"r{i}", "status": "ok", "system": "lorenz", "method": method,
                                      "gamma": 1.0 + i, "seed": 0, "test_rmse": 0.5})
    (res / "REPORT.md").write_text("[click](javascript:alert(1)) [home](https://example.org) "
                                   "![x]( JaVaScRiPt:alert(2))\n")
    secret = tmp_path / "secret.txt"
    secret.write_text("the user's secret")
    (res / "by_id" / "r0").mkdir(parents=True)
    (res / "by_id" / "r0" / "run.yaml").symlink_to(secret)
    site = tmp_path / "site"
    [page] = write_site([res], site)
    text = page.read_text()
    assert not re.search(r'(href|src)="\s*javascript', text, re.IGNORECASE)
    assert 'href="https://example.org"' in text
    from bench.studies.browse import unpack

    [data_file] = (site / "data").glob("*.js")
    packed = data_file.read_text()
    assert "<" not in packed
    data = json.dumps(unpack(packed.split(" = ", 1)[1].rstrip(";\n").strip('"')))
    assert "<!--<script>" in data  # the cell as it was, as data
    assert text.count("<script") == 4  # plotly, the tables' holder, the data, the page's code: nothing else opens
    assert "secret" not in data and "symbolic link" in data
    assert "secret" not in (site / "run.html").read_text()


def test_saved_estimates_of_the_wrong_shape_are_not_drawn(tmp_path) -> None:
    """An ``estimates.npz`` whose x is 1-D (or of another length than t) is left out of the plots,
    not a traceback; a well-formed one is drawn."""
    import numpy as np
    import pandas as pd

    from bench.studies.browse import _estimates

    run = tmp_path / "by_id" / "r0"
    run.mkdir(parents=True)
    ok = pd.DataFrame([{"run_id": "r0", "run_dir": str(run)}])
    np.savez(run / "estimates.npz", t=np.arange(4.0), x=np.arange(4.0), x_hat=np.arange(4.0))
    assert _estimates(ok, tmp_path) is None
    np.savez(run / "estimates.npz", t=np.arange(4.0), x=np.ones((3, 2)), x_hat=np.ones((3, 2)))
    assert _estimates(ok, tmp_path) is None
    np.savez(run / "estimates.npz", t=np.arange(4.0), x=np.ones((4, 2)), x_hat=np.ones((4, 2)))
    assert _estimates(ok, tmp_path) is not None


@pytest.mark.slow
def test_the_shipped_tables_browse_into_at_most_8_mb(tmp_path, monkeypatch) -> None:
    """Every shipped table, as a fresh clone has them (no run folders beside them): Plotly once,
    each table's data once, compressed; the whole site at most 8 MB."""
    from bench.studies import browse

    monkeypatch.setattr(browse, "_run_dir", lambda row, source: None)
    tables = sorted(p.parent for p in (ROOT / "results").glob("*/runs.csv"))
    assert len(tables) >= 6
    site = tmp_path / "site"
    browse.write_site(tables, site)
    size = sum(p.stat().st_size for p in site.rglob("*") if p.is_file())
    assert size <= 8_000_000, size
