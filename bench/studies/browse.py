"""A results browser: a static site, opened from disk without a server, for one or more results
folders.

``python -m bench.browse RESULTS_DIR [RESULTS_DIR ...] --out SITE`` writes ``SITE/index.html``,
Plotly once (``plotly.min.js``), each table's data once (``data/TABLE.js``: column by column, a
column of one value once, gzip-compressed: the page unpacks it with the browser's
``DecompressionStream``), and per table a page with

- its runs as a table that sorts (click a column's header) and filters (system, method,
  experiment, noise, test noise, status, and free text over every column), every setting column
  included;
- interactive plots (Plotly), drawn from the runs the filters keep: a metric against γ (or any
  swept key) per method, the mean over the kept runs at each value (seeds, and whatever else
  the filters leave) with a min–max band, the lines split by the columns that vary among the kept
  runs (experiment, noise, ...; or as the user picks); lip_sdp and lip_exact against γ with the
  line L = γ;
  for a run with saved estimates (``estimates.npz``), the estimated against the true states;
- the folder's ``REPORT.md`` rendered, if it has one;
- each run one click away (``run.html?t=TABLE&id=RUN_ID``, one page for every run): its metrics,
  its loss curve (``metrics.json``'s history) and its ``run.yaml`` where its folder is here (as
  for a shipped table, the row's columns where it is not), and a link back to its table.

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

FILTERS = ["task", "entry", "system", "method", "experiment", "noise", "test_noise", "status"]
MAX_YAML = 1 << 20  # bytes of a run.yaml shown


def _slug(text: str) -> str:
    return re.sub(r"[^A-Za-z0-9_-]+", "-", text).strip("-") or "table"


def _json(obj: object) -> str:
    """JSON safe inside a <script> element: no ``<``, ``>`` or ``&`` as such (``</script>`` would
    end it, ``<!--`` would change how the rest is read), each written as its JSON escape."""
    text = json.dumps(obj, allow_nan=False, default=str, separators=(",", ":"))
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


def run_files(row: pd.Series, source: Path) -> tuple[str | None, dict | None]:
    """A run's ``run.yaml`` text (None where its folder is not here, the file is too large, or
    is a symbolic link: its target may be any file of the machine) and its loss history
    (``metrics.json``'s ``history``: per epoch, train and val; None without one)."""
    run_dir = _run_dir(row, source)
    if run_dir is None:
        return None, None
    path, text = run_dir / "run.yaml", None
    if path.is_symlink():
        text = f"({path} is a symbolic link: not shown)"
    elif path.is_file() and path.stat().st_size <= MAX_YAML:
        text = path.read_text(errors="replace")
    equations = identified_equations(run_dir)
    if equations:  # a filter on a model learned from data: its model, shown with its config
        text = (text or "") + "\n# the identified model (sindy.json)\n" + "".join(f"#   {e}\n" for e in equations)
    history = None
    metrics = run_dir / "metrics.json"
    if metrics.is_file() and not metrics.is_symlink() and metrics.stat().st_size <= 16 * MAX_YAML:
        try:
            h = json.loads(metrics.read_text(errors="replace")).get("history")
            if isinstance(h, dict) and all(isinstance(h.get(k), list) for k in ("train", "val")):
                history = {k: _thinned([v for v in h[k] if isinstance(v, (int, float))]) for k in ("train", "val")}
        except (ValueError, AttributeError):
            history = None
    return text, history


def identified_equations(run_dir: Path) -> list[str]:
    """The identified model's equations of a filter on a SINDy model (``sindy.json``; [] for
    any other run, or a file that is a link, too large or not the suite's)."""
    path = run_dir / "sindy.json"
    if not path.is_file() or path.is_symlink() or path.stat().st_size > MAX_YAML:
        return []
    try:
        equations = json.loads(path.read_text(errors="replace")).get("equations", [])
    except (ValueError, AttributeError):
        return []
    return [str(e) for e in equations][:64] if isinstance(equations, list) else []


MAX_CURVE = 100  # points of a loss curve in the site (every k-th epoch beyond that, the last kept)


def _thinned(curve: list[float]) -> list[list[float]]:
    """A loss curve as ``[epoch, loss]`` pairs (from 1), at most :data:`MAX_CURVE` of them, 4
    significant digits."""
    step = max(1, -(-len(curve) // MAX_CURVE))
    keep = sorted({*range(0, len(curve), step), len(curve) - 1}) if curve else []
    return [[i + 1, float(f"{curve[i]:.4g}") if np.isfinite(curve[i]) else None] for i in keep]


def _compact(v: object) -> object:
    """A cell for the site's data: floats to 7 significant digits (the page shows 6), NaN and
    infinities as null."""
    if isinstance(v, (float, np.floating)):
        return float(f"{float(v):.7g}") if np.isfinite(v) else None
    if isinstance(v, (np.integer,)):
        return int(v)
    if isinstance(v, (np.bool_,)):
        return bool(v)
    return v


def encode_column(name: str, values: list) -> dict:
    """One column for the site's data, as small as it reads back exactly: one value once
    (``const``); few distinct values as a dictionary and codes (``dict``, ``codes``); strings of a
    long common start as it once and the rest (``prefix``, ``values``); else the values."""
    keys = [json.dumps(v, sort_keys=True) for v in values]
    distinct = list(dict.fromkeys(keys))
    if len(distinct) <= 1:
        return {"name": name, "const": values[0] if values else None}
    if len(distinct) <= max(2, len(values) // 4):
        index = {k: i for i, k in enumerate(distinct)}
        return {"name": name, "dict": [json.loads(k) for k in distinct], "codes": [index[k] for k in keys]}
    if all(isinstance(v, str) for v in values):
        import os

        prefix = os.path.commonprefix(values)
        if len(prefix) >= 8:
            return {"name": name, "prefix": prefix, "values": [v[len(prefix):] for v in values]}
    return {"name": name, "values": values}


def pack(data: dict) -> str:
    """A table's data as the site stores it: its JSON gzip-compressed, in base64 (a string: no
    character of it can end a script element); the page unpacks it with the browser's own
    ``DecompressionStream``."""
    import base64
    import gzip

    return base64.b64encode(gzip.compress(_json(data).encode(), mtime=0)).decode("ascii")


def unpack(text: str) -> dict:
    """:func:`pack` undone (for the tests and anyone reading a site's data without a browser)."""
    import base64
    import gzip

    return json.loads(gzip.decompress(base64.b64decode(text)))


def table_data(name: str, df: pd.DataFrame, source: Path) -> dict:
    """A table's data for its site, once: column by column (a column of one value once), the
    page's plots, and each run's run.yaml and loss history where its folder is here."""
    clean = df.astype(object).where(df.notna(), None)
    columns = [encode_column(c, [_compact(v) for v in clean[c]]) for c in clean.columns]
    yamls, histories = {}, {}
    for _, row in df.iterrows():
        text, history = run_files(row, source)
        if text is not None:
            yamls[str(row.run_id)] = text
        if history is not None:
            histories[str(row.run_id)] = history
    return {"name": name, "n": len(df), "columns": columns, "plots": plots(df, source), "yamls": yamls,
            "histories": histories}


def _page(title: str, body: str, scripts: str) -> str:
    return (f"<!doctype html><html lang='en'><head><meta charset='utf-8'><title>{html.escape(title)}</title>"
            f"<style>{CSS}</style></head><body><h1>{html.escape(title)}</h1>{body}{scripts}</body></html>\n")


CSS = """body{font-family:system-ui,sans-serif;margin:1.5em;color:#222}
table{border-collapse:collapse;font-size:12px}th,td{border:1px solid #ccc;padding:2px 6px;white-space:nowrap}
th{background:#f2f2f2;cursor:pointer;position:sticky;top:0}#runs-wrap{max-height:32em;overflow:auto}
.filters label{margin-right:1em}.plot{width:100%;max-width:900px;height:440px}
pre{background:#f7f7f7;padding:1em;overflow:auto}.report table td,.report table th{white-space:normal}"""

# The columns a band plot may be split by, when they vary among the rows the filters keep.
SPLIT = ["experiment", "system", "noise", "test_noise", "kkl.input_mode", "input", "test_input", "data.train_on",
         "entry", "task"]

DATA_JS = """
async function unpack(slug){  // a table's data: gzip-compressed JSON, base64 in data/SLUG.js
  const bytes = Uint8Array.from(atob(KKL.packed[slug]), c => c.charCodeAt(0));
  const stream = new Blob([bytes]).stream().pipeThrough(new DecompressionStream("gzip"));
  return JSON.parse(await new Response(stream).text());
}
function rowsOf(T){
  const rows = []; for (let i = 0; i < T.n; i++) rows.push({});
  for (const c of T.columns) for (let i = 0; i < T.n; i++)
    rows[i][c.name] = "codes" in c ? c.dict[c.codes[i]] : "prefix" in c ? c.prefix + c.values[i] : "values" in c ? c.values[i] : c.const;
  return rows;
}
function cell(v){ return v === null || v === undefined ? "" : String(v); }
function fmt(v){ return typeof v === "number" && !Number.isInteger(v) ? Number(v.toPrecision(6)).toString() : cell(v); }
const LAYOUT = {margin: {t: 70}, title: {x: 0.01, xanchor: "left", y: 0.97}};
"""

TABLE_JS = """
let T, RUNS, PLOTS, columns;
let sortKey = null, sortDir = 1;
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
      if (c === "run_id"){ const a = document.createElement("a"); a.href = "run.html?t=" + SLUG + "&id=" + encodeURIComponent(cell(r.run_id)); a.textContent = cell(r[c]); td.appendChild(a); }
      else td.textContent = fmt(r[c]);
      tr.appendChild(td);
    }
    body.appendChild(tr);
  }
  document.getElementById("count").textContent = rows.length + " of " + RUNS.length + " runs";
  for (const p of PLOTS) if (p.kind === "band") draw(p, rows);
}
function num(v){ return typeof v === "number" && isFinite(v) ? v : null; }
function splitColumns(rows, x){
  const choice = document.getElementById("split").value;
  if (choice === "none") return [];
  if (choice !== "auto") return [choice];
  return SPLIT.filter(c => c !== x && columns.includes(c) && new Set(rows.filter(r => r.status === "ok").map(r => cell(r[c]))).size > 1);
}
function bandTraces(rows, x, y, suffix, i0, split){
  const groups = {};
  for (const r of rows){ if (r.status !== "ok" || num(r[x]) === null || num(r[y]) === null) continue;
    const key = [r.method, ...split.map(c => c + "=" + fmt(r[c]))].join(" ");
    ((groups[key] ||= {})[r[x]] ||= []).push(r[y]); }
  const traces = []; let i = i0;
  for (const g of Object.keys(groups).sort()){
    const xs = Object.keys(groups[g]).map(Number).sort((a, b) => a - b);
    const vals = xs.map(v => groups[g][v]);
    const mean = vals.map(a => a.reduce((s, v) => s + v, 0) / a.length);
    const lo = vals.map(a => Math.min(...a)), hi = vals.map(a => Math.max(...a));
    const colour = "hsl(" + ((i * 67) % 360) + ", 65%, 45%)", fill = "hsla(" + ((i * 67) % 360) + ", 65%, 45%, 0.15)";
    traces.push({type: "scatter", x: xs.concat(xs.slice().reverse()), y: hi.concat(lo.slice().reverse()), fill: "toself",
                 fillcolor: fill, line: {width: 0}, hoverinfo: "skip", showlegend: false, legendgroup: g + suffix});
    traces.push({type: "scatter", mode: "lines+markers", name: g + suffix, x: xs, y: mean, line: {color: colour},
                 legendgroup: g + suffix});
    i += 1;
  }
  return traces;
}
function draw(p, rows){
  let data = [], i = 0;
  const split = splitColumns(rows, p.x);
  for (const y of p.ys){ const t = bandTraces(rows, p.x, y, p.ys.length > 1 ? " " + y : "", i, split); data = data.concat(t); i += t.length / 2; }
  if (p.diagonal){
    const xs = [...new Set(rows.map(r => num(r[p.x])).filter(v => v !== null))].sort((a, b) => a - b);
    data.push({type: "scatter", mode: "lines", name: "L = " + p.x, x: xs, y: xs, line: {dash: "dot", color: "black"}});
  }
  const title = p.title + (split.length ? " (split by " + split.join(", ") + ")" : "");
  Plotly.react(p.id, data, Object.assign({}, LAYOUT, p.layout, {title: Object.assign({}, LAYOUT.title, {text: title})}), {responsive: true});
}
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
  const split = document.getElementById("split");
  for (const c of SPLIT.filter(c => columns.includes(c))){ const o = document.createElement("option"); o.value = c; o.textContent = c; split.appendChild(o); }
  split.onchange = render;
  document.getElementById("filter-text").oninput = render;
  for (const p of PLOTS) if (p.kind === "static")
    Plotly.newPlot(p.id, p.data, Object.assign({}, LAYOUT, p.layout, {title: Object.assign({}, LAYOUT.title, {text: p.title})}), {responsive: true});
  render();
}
async function start(){
  T = await unpack(SLUG); RUNS = rowsOf(T); PLOTS = T.plots; columns = T.columns.map(c => c.name);
  for (const p of PLOTS){ const d = document.createElement("div"); d.className = "plot"; d.id = p.id; document.getElementById("plots").appendChild(d); }
  build();
}
document.addEventListener("DOMContentLoaded", start);
"""

# A run's page: one page for every run of every table, ``run.html?t=TABLE&id=RUN_ID``, drawn from
# the table's data file.
METRIC_KEYS = ["status", "system", "method", "experiment", "seed", "noise", "test_noise", "gamma", "train_mse",
               "val_mse", "test_mse", "test_rmse", "trivial_rmse", "test_smape", "test_smape_component", "lip_sdp",
               "lip_exact", "lip_lower", "bound", "bound_corrected", "bound_heldout", "diverged", "fit_seconds",
               "task", "entry", "setting", "score"]

RUN_JS = """
const q = new URLSearchParams(location.search), SLUG = q.get("t") || "", ID = q.get("id") || "";
async function show(){
  if (!(SLUG in KKL.packed)) return;
  const T = await unpack(SLUG);
  const row = rowsOf(T).find(r => cell(r.run_id) === ID);
  document.querySelector("h1").textContent = "run " + ID;
  const back = document.getElementById("back"); back.href = SLUG + ".html"; back.textContent = T.name;
  if (!row){ document.getElementById("note").textContent = "no run " + ID + " in this table"; return; }
  const body = document.querySelector("#metrics tbody");
  const keys = METRIC_KEYS.concat(Object.keys(row).filter(k => k.startsWith("rmse_") || k.startsWith("ratio_")));
  for (const k of keys){ if (!(k in row) || row[k] === null) continue;
    const tr = document.createElement("tr"), a = document.createElement("td"), b = document.createElement("td");
    a.textContent = k; b.textContent = fmt(row[k]); tr.appendChild(a); tr.appendChild(b); body.appendChild(tr); }
  const h = T.histories[ID];
  if (h){
    Plotly.newPlot("plot-loss", [{type: "scatter", mode: "lines", name: "training loss", x: h.train.map(p => p[0]), y: h.train.map(p => p[1])},
                                 {type: "scatter", mode: "lines", name: "validation loss", x: h.val.map(p => p[0]), y: h.val.map(p => p[1])}],
                   Object.assign({}, LAYOUT, {title: Object.assign({}, LAYOUT.title, {text: "loss per epoch"}),
                                 xaxis: {title: {text: "epoch"}}, yaxis: {title: {text: "mean squared error"}, type: "log"}}), {responsive: true});
  } else document.getElementById("plot-loss").style.display = "none";
  const pre = document.getElementById("config");
  if (ID in T.yamls){ document.getElementById("note").textContent = "its run.yaml:"; pre.textContent = T.yamls[ID]; }
  else { document.getElementById("note").textContent = "the run's folder is not here: the row's columns";
         pre.textContent = Object.entries(row).filter(([k, v]) => v !== null).map(([k, v]) => k + ": " + cell(v)).join("\\n"); }
}
if (/^[A-Za-z0-9_-]+$/.test(SLUG)){
  const s = document.createElement("script"); s.src = "data/" + SLUG + ".js"; s.onload = show; document.head.appendChild(s);
}
"""


def run_page() -> str:
    """The page of every run (``run.html?t=TABLE&id=RUN_ID``): the row's metrics, its loss curve
    (from the run's ``metrics.json`` where its folder was there), its config, a link to its table."""
    body = ("<p><a id='back' href='index.html'>its table</a> · <a href='index.html'>all tables</a></p>"
            "<h2>Metrics</h2><table id='metrics'><tbody></tbody></table><div class='plot' id='plot-loss'></div>"
            "<h2>Config</h2><p id='note'></p><pre id='config'></pre>")
    scripts = (f"<script src='plotly.min.js'></script><script>window.KKL = {{packed: {{}}}};\n{DATA_JS}\n"
               f"const METRIC_KEYS = {_json(METRIC_KEYS)};</script><script>{RUN_JS}</script>")
    return _page("run", body, scripts)


def table_page(name: str, slug: str, report_html: str, has_filters: list[str]) -> str:
    """A table's page: filters, the sortable table, the plots (its data: ``data/SLUG.js``), the
    rendered report."""
    filters = "".join(f"<label>{k} <select id='filter-{k}'><option value=''>all</option></select></label>"
                      for k in has_filters)
    body = (f"<p><a href='index.html'>all tables</a> · source: {html.escape(name)}</p>"
            f"<div class='filters'>{filters}<label>text <input id='filter-text' size='24'></label>"
            f"<span id='count'></span></div><div id='runs-wrap'><table id='runs'><thead><tr></tr></thead>"
            f"<tbody></tbody></table></div><h2>Plots</h2><p><label>split the lines by <select id='split'>"
            f"<option value='auto'>the columns that vary</option><option value='none'>nothing (method only)</option>"
            f"</select></label></p><div id='plots'></div>{report_html}")
    scripts = (f"<script src='plotly.min.js'></script><script>window.KKL = {{packed: {{}}}};</script>"
               f"<script src='data/{slug}.js'></script><script>{DATA_JS}\nconst SLUG = {_json(slug)}, "
               f"FILTERS = {_json(has_filters)}, SPLIT = {_json(SPLIT)};\n{TABLE_JS}</script>")
    return _page(name, body, scripts)


def report_html(source: Path) -> str:
    """The folder's REPORT.md rendered (its own HTML shown as text, unsafe links dropped), or ""."""
    report = source / "REPORT.md"
    if not report.is_file():
        return ""
    import markdown

    text = html.escape(report.read_text(errors="replace"), quote=False)  # its own HTML is shown, not run
    return f"<h2>Report</h2><div class='report'>{_safe_links(markdown.markdown(text, extensions=['tables']))}</div>"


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
    """Write the site for ``sources`` (results folders or runs.csv files) into ``out``: Plotly
    once (``plotly.min.js``), each table's data once (``data/SLUG.js``), a page per table and one
    page for every run (``run.html``); returns the table pages."""
    from plotly.offline import get_plotlyjs

    check_site_folder(out)
    out.mkdir(parents=True, exist_ok=True)
    (out / SITE_MARK).write_text("written by python -m bench.browse: it rewrites this folder\n")
    (out / "data").mkdir(exist_ok=True)
    (out / "plotly.min.js").write_text(get_plotlyjs())
    (out / "run.html").write_text(run_page())
    pages, links = [], []
    for source in sources:
        folder = source if source.is_dir() else source.parent
        df = load(source)
        if df.empty:
            raise PlotError(f"{source}: an empty table")
        slug = _slug(str(folder))
        data = table_data(str(folder), df, folder)
        (out / "data" / f"{slug}.js").write_text(f"KKL.packed[{_json(slug)}] = {_json(pack(data))};\n")
        page = out / f"{slug}.html"
        page.write_text(table_page(str(folder), slug, report_html(folder), [k for k in FILTERS if k in df.columns]))
        pages.append(page)
        links.append(f"<li><a href='{html.escape(page.name)}'>{html.escape(str(folder))}</a> ({len(df)} runs)</li>")
    (out / "index.html").write_text(_page("kkl-bench results", f"<ul>{''.join(links)}</ul>", ""))
    return pages


EPILOG = """examples:
  python -m bench.browse outputs                       # then open outputs/site/index.html
  python -m bench.browse results/paper results/qube results/double_pendulum results/designs results/inputs --out /tmp/results-site

docs: docs/results-table.md (the columns)
"""
