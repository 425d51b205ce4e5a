"""``python -m bench.configdoc``: writes ``docs/configuration.md``, every config key with its
default and meaning, read from the records themselves (so the page cannot drift from the code;
a test checks that the shipped page is what this writes)."""

from __future__ import annotations

import dataclasses
from pathlib import Path
from typing import Any

from bench.certificates.config import LipschitzConfig
from bench.config.registry import load_target, options, target_of
from bench.config.spec import RunConfig
from bench.data.datasets import DataConfig
from bench.data.kkl import KKLConfig
from bench.records import Record
from bench.training.config import TrainConfig

OUT = Path("docs") / "configuration.md"  # (relative: a checkout's docs when run from its root)


def _default(f: dataclasses.Field) -> str:
    if f.default is not dataclasses.MISSING:
        v = f.default
    elif f.default_factory is not dataclasses.MISSING:
        v = f.default_factory()
    else:
        return "(required)"
    return "null" if v is None else f"`{v!r}`" if not isinstance(v, str) else f"`{v}`" if v else '`""`'


def _range(f: dataclasses.Field) -> str:
    m = f.metadata
    parts = [f"{op} {m[k]:g}" for k, op in (("gt", ">"), ("ge", "≥"), ("lt", "<"), ("le", "≤"))
             if m.get(k) is not None]
    return ", ".join(parts)


def _type(cls: type, name: str) -> str:
    from typing import get_type_hints

    return str(get_type_hints(cls)[name]).replace("typing.", "").replace("<class '", "").replace("'>", "")


def record_table(cls: type[Record], prefix: str) -> list[str]:
    rows = ["| key | default | type, range | meaning |", "|---|---|---|---|"]
    for f in dataclasses.fields(cls):
        if not f.init:
            continue
        rng = _range(f)
        kind = _type(cls, f.name) + (f"; {rng}" if rng else "")
        cells = [f"`{prefix}{f.name}`", _default(f), kind, f.metadata.get("doc", "")]
        rows.append("| " + " | ".join(c.replace("|", "\\|") for c in cells) + " |")
    return rows


def page() -> str:
    out: list[str] = [
        "# Configuration: every key",
        "",
        "Written by `python -m bench.configdoc` from the config records (`bench/records.py`): each",
        "key's default lives in exactly one record, which also checks it. Override any key on the",
        "command line (`python -m bench.run KEY=VALUE`); an unknown key, with or without `+`, a",
        "wrong type or a value out of range stops the run with one line naming the key. Every key",
        "below that can differ between runs has a column in `runs.csv` (named by the key; the",
        "method's `gamma`, `weight` and `hidden`, and `train.optimizer`, `train.epochs`, keep the",
        "first columns' names `gamma`, `weight`, `hidden`, `optimizer`, `epochs`).",
        "",
        "## Top level (`bench.config.spec.RunConfig`)",
        "",
        *record_table(RunConfig, ""),
        "",
        "## `train` (`bench.training.config.TrainConfig`; `train=adam` is these defaults, `train=paper` the paper's SGD)",
        "",
        *record_table(TrainConfig, "train."),
        "",
        "## `data` (`bench.data.datasets.DataConfig`)",
        "",
        *record_table(DataConfig, "data."),
        "",
        "## `kkl` (`bench.data.kkl.KKLConfig`)",
        "",
        *record_table(KKLConfig, "kkl."),
        "",
        "## `lipschitz` (`bench.certificates.lipsdp.LipschitzConfig`)",
        "",
        *record_table(LipschitzConfig, "lipschitz."),
        "",
        "## Systems (`system=NAME`; `system.params.*` are the fields of the class `_target_` names)",
        "",
    ]
    for name, path in options("system").items():
        cls = load_target(target_of(path), "system")
        params = ", ".join(f"`{p}` = {getattr(cls, p)!r}" for p in cls.param_names()) or "none"
        inputs = f"; inputs {', '.join(cls.inputs)} ({cls.input_doc})" if cls.inputs else ""
        out.append(f"- `{name}` (`{cls.__module__}.{cls.__name__}`): params {params}; "
                   f"t_end {cls.t_end:g}, burn_in {cls.burn_in:g}, n_z {len(cls.kkl_B)}{inputs}")
    out += ["", "## Inputs (`input=NAME`, `test_input=NAME`; `input.*` are the fields of the record `_target_` "
            "names; `test_input=same`, the default, tests on the training's family and keys)", ""]
    for name, path in options("input").items():
        cls = load_target(target_of(path), "input")
        table = record_table(cls, "input.")
        out += [f"### `{name}` (`{cls.__module__}.{cls.__name__}`)", "",
                *(table if len(table) > 2 else ["no keys"]), ""]
    out += ["", "## Methods (`method=NAME`; `method.*` are the fields of the record `_target_` names)", ""]
    for name, path in options("method").items():
        cls: Any = load_target(target_of(path), "method")
        out += [f"### `{name}` (`{cls.__module__}.{cls.__name__}`)", "", *record_table(cls, "method."), ""]
    return "\n".join(out).rstrip() + "\n"
