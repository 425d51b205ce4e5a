"""A results browser: a static site, opened from disk without a server, for one or more results
folders.

``python -m bench.browse RESULTS_DIR [RESULTS_DIR ...] --out SITE`` writes ``SITE/index.html``
and, per table, a page with

- its runs as a table that sorts (click a column's header) and filters (system, method,
  experiment, noise, test noise, status, and free text over every column), every setting column
  included;
- interactive plots (Plotly), drawn from the runs the filters keep: a metric against γ (or any
  swept key) per method, the mean over the kept runs at each value (seeds, and whatever else
  the filters leave) with a min–max band; lip_sdp and lip_exact against γ with the line L = γ;
  for a run with saved estimates (``estimates.npz``), the estimated against the true states;
- the folder's ``REPORT.md`` rendered, if it has one;
- each run's ``run.yaml`` one click away (a page per run; where the run's folder is not there, as
  for a shipped table, the row's settings instead).

Everything read from a table or a run folder is data: it is escaped into the page, never run.
"""

from __future__ import annotations

import html
import json
import re
from pathlib import Path

import numpy as np
import pandas as pd

from bench.store.results import load
from bench.studies.table_plot import METRICS, PlotError, default_x, settings, spans_a_decade

FILTERS = ["system", "method", "experiment", "noise", "test_noise", "status"]
MAX_YAML = 1 << 20  # bytes of a run.yaml shown


def _slug(text: str) -> str:
    return re.sub(r"[^A-Za-z0-9_-]+", "-", text).strip("-") or "table"


def _json(obj: object) -> str:
    """JSON safe inside a <script> element: no ``<``, ``>`` or ``&`` as such (``</script>`` would
    end it, ``<!--`` would change how the rest is read), each written as its JSON escape."""
    text = json.dumps(obj, allow_nan=False, default=str)
    return text.replace("<", "\\u003c").replace(">", "\\u003e").replace("&", "\\u0026")


# The URL schemes a report's links may have (any other, javascript: above all, is dropped).
SAFE_SCHEMES = ("http", "https", "mailto")


def _safe_links(rendered: str) -> str:
    """A rendered report with every link and image source whose scheme is not in
    :data:`SAFE_SCHEMES` replaced by ``#`` (relative links kept)."""
    def check(match: re.Match) -> str:
        url = html.unescape(match.group(2))
        bare = "".join(ch for ch in url if ch > " ").lower()
        scheme = re.match(r"([a-z][a-z0-9+.-]*):", bare)
        if scheme and scheme.group(1) not in SAFE_SCHEMES:
            return f'{match.group(1)}="#"'
        return match.group(0)

    return re.sub(r'\b(href|src)="([^"]*)"', check, rendered)


def _records(df: pd.DataFrame) -> list[dict]:
    clean = df.astype(object).where(df.notna(), None)
    out = []
    for row in clean.to_dict("records"):
        out.append({k: (None if isinstance(v, float) and not np.isfinite(v) else v) for k, v in row.items()})
    return out


def _axis(values: pd.Series) -> dict:
    return {"type": "log"} if spans_a_decade(values) else {}


def plots(df: pd.DataFrame, source: Path) -> list[dict]:
    """The page's figures: ``band`` plots (``x``, ``ys``: drawn in the page from the rows the
    filters keep, per method the mean over the rest with a min–max band; ``diagonal``: the line
    L = x) and ``static`` ones (Plotly ``data``)."""
    ok = df[df.status == "ok"]
    figures: list[dict] = []
    if ok.empty:
        return figures
    metric = next((m for m in METRICS if m in ok and ok[m].notna().any()), None)
    try:
        x = "gamma" if "gamma" in settings(ok) else default_x(ok)
    except PlotError:
        x = None
    if metric and x:
        figures.append({"id": "plot-metric", "kind": "band", "title": f"{metric} against {x}", "x": x,
                        "ys": [metric], "diagonal": False,
                        "layout": {"xaxis": {"title": {"text": x}, **_axis(ok[x])},
                                   "yaxis": {"title": {"text": metric}, **_axis(ok[metric])}}})
    if "gamma" in ok and ok.lip_sdp.notna().any() and ok.gamma.notna().any():
        ys = [c for c in ("lip_sdp", "lip_exact") if ok[c].notna().any()]
        figures.append({"id": "plot-lipschitz", "kind": "band", "x": "gamma", "ys": ys, "diagonal": True,
                        "title": "certified (lip_sdp) and exact constants against γ, with L = γ",
                        "layout": {"xaxis": {"title": {"text": "γ"}, "type": "log"},
                                   "yaxis": {"title": {"text": "Lipschitz constant"}, "type": "log"}}})
    est = _estimates(ok, source)
    if est is not None:
        figures.append(est)
    return figures


def _estimates(ok: pd.DataFrame, source: Path) -> dict | None:
    """The first run with saved estimates: estimated against true states over time."""
    for _, row in ok.iterrows():
        run_dir = _run_dir(row, source)
        path = run_dir / "estimates.npz" if run_dir else None
        if path is None or not path.is_file():
            continue
        try:
            with np.load(path, allow_pickle=False) as e:
                t, x, x_hat = e["t"], e["x"], e["x_hat"]
        except (OSError, ValueError, KeyError):
            continue
        if not (t.ndim == 1 and x.ndim == 2 and x.shape == x_hat.shape and len(t) == len(x)
                and all(a.dtype.kind in "iuf" for a in (t, x, x_hat))):
            continue  # not a run's estimates (shapes or types): not drawn
        data = []
        for i in range(x.shape[1]):
            data.append({"type": "scatter", "mode": "lines", "name": f"x{i + 1}", "x": t.tolist(),
                         "y": x[:, i].tolist(), "line": {"width": 1}})
            data.append({"type": "scatter", "mode": "lines", "name": f"x{i + 1} estimated", "x": t.tolist(),
                         "y": x_hat[:, i].tolist(), "line": {"dash": "dash", "width": 1}})
        return {"id": "plot-estimates", "kind": "static", "title": f"estimated against true states (run {row.run_id})",
                "data": data, "layout": {"xaxis": {"title": {"text": "t"}}}}
    return None


def _run_dir(row: pd.Series, source: Path) -> Path | None:
    """A row's run folder, if it is there: ``by_id/RUN_ID`` beside the table, or ``run_dir``."""
    for candidate in (source / "by_id" / str(row.run_id), Path(str(row.run_dir or ""))):
        if str(candidate) and candidate.is_dir():
            return candidate
    return None


def run_page(row: pd.Series, source: Path) -> str:
    """A run's page: its run.yaml (escaped), or the row's settings where its folder is not there."""
    run_dir = _run_dir(row, source)
    path = run_dir / "run.yaml" if run_dir else None
    if path is not None and path.is_symlink():  # (its target may be any file of the machine)
        text, note = "", f"{path} is a symbolic link: not shown"
    elif path is not None and path.is_file() and path.stat().st_size <= MAX_YAML:
        text, note = path.read_text(errors="replace"), f"{path}"
    else:
        keys = {k: v for k, v in row.items() if pd.notna(v)}
        text = "\n".join(f"{k}: {v}" for k, v in keys.items())
        note = "the run's folder is not here: the row's columns"
    return _page(f"run {row.run_id}", f"<p>{html.escape(note)}</p><pre>{html.escape(text)}</pre>", "")


def _page(title: str, body: str, scripts: str) -> str:
    return (f"<!doctype html><html lang='en'><head><meta charset='utf-8'><title>{html.escape(title)}</title>"
            f"<style>{CSS}</style></head><body><h1>{html.escape(title)}</h1>{body}{scripts}</body></html>\n")


CSS = """body{font-family:system-ui,sans-serif;margin:1.5em;color:#222}
table{border-collapse:collapse;font-size:12px}th,td{border:1px solid #ccc;padding:2px 6px;white-space:nowrap}
th{background:#f2f2f2;cursor:pointer;position:sticky;top:0}#runs-wrap{max-height:32em;overflow:auto}
.filters label{margin-right:1em}.plot{width:100%;max-width:900px;height:420px}
pre{background:#f7f7f7;padding:1em;overflow:auto}.report table td,.report table th{white-space:normal}"""

TABLE_JS = """
const columns = Object.keys(RUNS[0] || {});
let sortKey = null, sortDir = 1;
function cell(v){ return v === null || v === undefined ? "" : String(v); }
function render(){
  const f = {}; for (const k of FILTERS){ const s = document.getElementById("filter-" + k); if (s && s.value !== "") f[k] = s.value; }
  const text = document.getElementById("filter-text").value.toLowerCase();
  let rows = RUNS.filter(r => Object.entries(f).every(([k, v]) => cell(r[k]) === v)
      && (!text || columns.some(c => cell(r[c]).toLowerCase().includes(text))));
  if (sortKey !== null){
    rows = rows.slice().sort((a, b) => {
      const x = a[sortKey], y = b[sortKey];
      if (x === y) return 0; if (x === null) return 1; if (y === null) return -1;
      return (typeof x === "number" && typeof y === "number" ? x - y : cell(x).localeCompare(cell(y))) * sortDir; });
  }
  const body = document.querySelector("#runs tbody"); body.innerHTML = "";
  for (const r of rows){
    const tr = document.createElement("tr");
    for (const c of columns){
      const td = document.createElement("td");
      if (c === "run_id"){ const a = document.createElement("a"); a.href = "runs/" + r.run_id + ".html"; a.textContent = cell(r[c]); td.appendChild(a); }
      else td.textContent = fmt(r[c]);
      tr.appendChild(td);
    }
    body.appendChild(tr);
  }
  document.getElementById("count").textContent = rows.length + " of " + RUNS.length + " runs";
  for (const p of PLOTS) if (p.kind === "band") draw(p, rows);
}
function num(v){ return typeof v === "number" && isFinite(v) ? v : null; }
function bandTraces(rows, x, y, suffix, i0){
  const byMethod = {};
  for (const r of rows){ if (r.status !== "ok" || num(r[x]) === null || num(r[y]) === null) continue;
    ((byMethod[r.method] ||= {})[r[x]] ||= []).push(r[y]); }
  const traces = []; let i = i0;
  for (const m of Object.keys(byMethod).sort()){
    const xs = Object.keys(byMethod[m]).map(Number).sort((a, b) => a - b);
    const vals = xs.map(v => byMethod[m][v]);
    const mean = vals.map(a => a.reduce((s, v) => s + v, 0) / a.length);
    const lo = vals.map(a => Math.min(...a)), hi = vals.map(a => Math.max(...a));
    const colour = "hsl(" + ((i * 67) % 360) + ", 65%, 45%)", fill = "hsla(" + ((i * 67) % 360) + ", 65%, 45%, 0.15)";
    traces.push({type: "scatter", x: xs.concat(xs.slice().reverse()), y: hi.concat(lo.slice().reverse()), fill: "toself",
                 fillcolor: fill, line: {width: 0}, hoverinfo: "skip", showlegend: false, legendgroup: m + suffix});
    traces.push({type: "scatter", mode: "lines+markers", name: m + suffix, x: xs, y: mean, line: {color: colour},
                 legendgroup: m + suffix});
    i += 1;
  }
  return traces;
}
function draw(p, rows){
  let data = [], i = 0;
  for (const y of p.ys){ const t = bandTraces(rows, p.x, y, p.ys.length > 1 ? " " + y : "", i); data = data.concat(t); i += t.length / 2; }
  if (p.diagonal){
    const xs = [...new Set(rows.map(r => num(r[p.x])).filter(v => v !== null))].sort((a, b) => a - b);
    data.push({type: "scatter", mode: "lines", name: "L = " + p.x, x: xs, y: xs, line: {dash: "dot", color: "black"}});
  }
  Plotly.react(p.id, data, Object.assign({title: {text: p.title}, margin: {t: 40}}, p.layout), {responsive: true});
}
function fmt(v){ return typeof v === "number" && !Number.isInteger(v) ? Number(v.toPrecision(6)).toString() : cell(v); }
function build(){
  const head = document.querySelector("#runs thead tr");
  for (const c of columns){
    const th = document.createElement("th"); th.textContent = c;
    th.onclick = () => { sortDir = sortKey === c ? -sortDir : 1; sortKey = c; render(); };
    head.appendChild(th);
  }
  for (const k of FILTERS){
    const s = document.getElementById("filter-" + k); if (!s) continue;
    [...new Set(RUNS.map(r => cell(r[k])))].sort().forEach(v => { const o = document.createElement("option"); o.value = v; o.textContent = v; s.appendChild(o); });
    s.onchange = render;
  }
  document.getElementById("filter-text").oninput = render;
  for (const p of PLOTS) if (p.kind === "static")
    Plotly.newPlot(p.id, p.data, Object.assign({title: {text: p.title}, margin: {t: 40}}, p.layout), {responsive: true});
  render();
}
document.addEventListener("DOMContentLoaded", build);
"""


def table_page(name: str, df: pd.DataFrame, source: Path) -> str:
    """A table's page: filters, the sortable table, the plots, the rendered report."""
    filters = "".join(f"<label>{k} <select id='filter-{k}'><option value=''>all</option></select></label>"
                      for k in FILTERS if k in df.columns)
    figures = plots(df, source)
    plot_divs = "".join(f"<div class='plot' id='{f['id']}'></div>" for f in figures)
    report = source / "REPORT.md"
    rendered = ""
    if report.is_file():
        import markdown

        text = html.escape(report.read_text(errors="replace"), quote=False)  # its own HTML is shown, not run
        rendered = (f"<h2>Report</h2><div class='report'>"
                    f"{_safe_links(markdown.markdown(text, extensions=['tables']))}</div>")
    body = (f"<p><a href='index.html'>all tables</a> · source: {html.escape(str(source))}</p>"
            f"<div class='filters'>{filters}<label>text <input id='filter-text' size='24'></label>"
            f"<span id='count'></span></div><div id='runs-wrap'><table id='runs'><thead><tr></tr></thead>"
            f"<tbody></tbody></table></div><h2>Plots</h2>{plot_divs}{rendered}")
    data = (f"<script>const RUNS = {_json(_records(df))};\nconst FILTERS = {_json(FILTERS)};\n"
            f"const PLOTS = {_json(figures)};</script>")
    return _page(name, body, f"<script src='plotly.min.js'></script>{data}<script>{TABLE_JS}</script>")


# The file that marks a folder as a browser's site (the browser rewrites only such folders).
SITE_MARK = ".kkl-browse"


def check_site_folder(out: Path) -> None:
    """``--out`` must be a new or empty folder, or one the browser wrote before (with its
    :data:`SITE_MARK`): never a file, nor a folder of something else (a docs build's ``site/``)."""
    if out.exists() and not out.is_dir():
        raise ValueError(f"--out {out}: a file; give a folder for the site")
    if out.is_dir() and any(out.iterdir()) and not (out / SITE_MARK).is_file():
        raise ValueError(f"--out {out}: a folder the browser did not write (no {SITE_MARK}); "
                         "give a new or empty folder")


def write_site(sources: list[Path], out: Path) -> list[Path]:
    """Write the site for ``sources`` (results folders or runs.csv files) into ``out``; returns
    the table pages."""
    from plotly.offline import get_plotlyjs

    check_site_folder(out)
    out.mkdir(parents=True, exist_ok=True)
    (out / SITE_MARK).write_text("written by python -m bench.browse: it rewrites this folder\n")
    (out / "runs").mkdir(exist_ok=True)
    (out / "plotly.min.js").write_text(get_plotlyjs())
    pages, links = [], []
    for source in sources:
        folder = source if source.is_dir() else source.parent
        df = load(source)
        if df.empty:
            raise PlotError(f"{source}: an empty table")
        name = _slug(str(folder))
        page = out / f"{name}.html"
        page.write_text(table_page(str(folder), df, folder))
        for _, row in df.iterrows():
            (out / "runs" / f"{_slug(str(row.run_id))}.html").write_text(run_page(row, folder))
        pages.append(page)
        links.append(f"<li><a href='{html.escape(page.name)}'>{html.escape(str(folder))}</a> ({len(df)} runs)</li>")
    (out / "index.html").write_text(_page("kkl-bench results", f"<ul>{''.join(links)}</ul>", ""))
    return pages


EPILOG = """examples:
  python -m bench.browse outputs                       # then open outputs/site/index.html
  python -m bench.browse results/paper results/qube results/double_pendulum results/designs results/inputs --out /tmp/results-site

docs: docs/results-table.md (the columns)
"""
