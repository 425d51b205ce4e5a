"""MkDocs hook: the shipped studies' figures and REPORTs (``results/*/``) become pages and images
of the site under ``results/``, so the study pages show them without a copy in ``docs/``."""

from __future__ import annotations

from pathlib import Path

from mkdocs.structure.files import File, Files

ROOT = Path(__file__).resolve().parent.parent


def on_files(files: Files, config) -> Files:  # noqa: ANN001 - MkDocs' config object
    for path in sorted((ROOT / "results").glob("*/*")):
        if path.suffix in (".png", ".md"):
            files.append(File(str(path.relative_to(ROOT)), src_dir=str(ROOT), dest_dir=config["site_dir"],
                              use_directory_urls=config["use_directory_urls"]))
    return files
