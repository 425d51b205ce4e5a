"""MkDocs hook: the shipped studies' figures and REPORTs (``results/*/``) become pages and images
of the site under ``results/``, so the study pages show them without a copy in ``docs/``."""

from __future__ import annotations

import re
from pathlib import Path

from mkdocs.structure.files import File, Files

ROOT = Path(__file__).resolve().parent.parent


def on_config(config):  # noqa: ANN001, ANN201 - MkDocs' config object
    """Every task's generated page in the nav, under the leaderboard's tasks."""
    from bench.studies.tasks import tasks

    for item in config["nav"] or []:
        if isinstance(item, dict) and "Leaderboard" in item:
            item["Leaderboard"].append({"Each task": [{name: f"tasks/{name}.md"} for name in tasks()]})
    return config


def on_files(files: Files, config) -> Files:  # noqa: ANN001 - MkDocs' config object
    for path in sorted((ROOT / "results").glob("*/*")):
        if path.suffix in (".png", ".md"):
            files.append(File(str(path.relative_to(ROOT)), src_dir=str(ROOT), dest_dir=config["site_dir"],
                              use_directory_urls=config["use_directory_urls"]))
    from bench.studies.tasks import task_page, tasks  # every task's page, from its file in conf/task/

    for task in tasks().values():
        files.append(File.generated(config, f"tasks/{task.name}.md", content=task_page(task)))
    return files


TASKS_MARKER = "<!-- tasks -->"


PERF_MARKER = "<!-- perf-table -->"
# The command of each benchmark group (``python benchmarks/perf.py --only GROUP``, or the whole run).
PERF_COMMANDS = {"sweep": "--only sweep", "table": "--only table", "paper": "--only paper",
                 "batching": "--only batching", "identity": "--only identity", "hydra": "--only hydra",
                 "reference": "--only reference --reference DIR"}


STUDY_MARKER = "<!-- study-times -->"


def study_times() -> str:
    """Each shipped study's ``timings.csv`` as one table (seconds per sweep, part and total)."""
    import csv

    lines = ["| study | part | seconds |", "|---|---|---|"]
    for path in sorted((ROOT / "results").glob("*/timings.csv")):
        for r in csv.DictReader(path.open()):
            lines.append(f"| {path.parent.name} | {r['sweep']} | {float(r['seconds']):.0f} |")
    return "\n".join(lines) if len(lines) > 2 else "(no results/*/timings.csv yet)"


# The docstrings' cross-references (``:meth:`name```, the Sphinx roles), as the API page's HTML has
# them after the docstring's Markdown: the role's name before the code.
ROLE = re.compile(r":(?:meth|func|class|data|mod|attr|exc|obj|ref):(<code>.*?</code>)")


def on_page_content(html: str, page, config, files) -> str:  # noqa: ANN001 - MkDocs' objects
    """The docstrings' Sphinx roles rendered as the code they name (no ``:meth:`` shown)."""
    return ROLE.sub(r"\1", html)


def on_page_markdown(markdown: str, page, config, files) -> str:  # noqa: ANN001 - MkDocs' objects
    """The performance page's tables: ``results/perf.csv`` as written by ``benchmarks/perf.py``,
    and the studies' ``timings.csv``."""
    if STUDY_MARKER in markdown:
        markdown = markdown.replace(STUDY_MARKER, study_times())
    if TASKS_MARKER in markdown:
        from bench.studies.tasks import tasks, tasks_table

        markdown = markdown.replace(TASKS_MARKER, tasks_table(tasks().values()))
    if PERF_MARKER not in markdown:
        return markdown
    import csv

    path = ROOT / "results" / "perf.csv"
    rows = list(csv.DictReader(path.open())) if path.is_file() else []
    lines = ["| benchmark | variant | seconds | ratio | note | command |", "|---|---|---|---|---|---|"]
    for r in rows:
        cmd = f"`python benchmarks/perf.py {PERF_COMMANDS.get(r['benchmark'], '')}`".replace(" `", "`")
        cells = [r["benchmark"], r["variant"], f"{float(r['seconds']):.3g}" if r["seconds"] else "",
                 f"{float(r['ratio']):.3g}" if r["ratio"] else "", r["note"], cmd]
        lines.append("| " + " | ".join(c.replace("|", "\\|") for c in cells) + " |")
    return markdown.replace(PERF_MARKER, "\n".join(lines) if rows else "(no results/perf.csv yet)")
