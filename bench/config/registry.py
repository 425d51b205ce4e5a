"""Where systems and methods come from: the YAML options of the ``system`` and ``method`` config
groups, in this suite's ``conf/`` and in every folder of ``hydra.searchpath``. Each option names
its record by ``_target_`` (a ``System`` subclass, or a method's ``MethodConfig``); nothing else
lists them, so a new system or method is its own file plus its own YAML."""

from __future__ import annotations

import importlib
import importlib.util
from collections.abc import Iterable
from pathlib import Path
from typing import Any

import yaml

from bench.records import ConfigError
from bench.store.paths import conf_dir

CONF_DIR = conf_dir()


def searchpath_dirs(entries: Iterable[str]) -> list[Path]:
    """The folders of ``hydra.searchpath`` entries (``file://PATH`` or ``pkg://MODULE``)."""
    out = []
    for entry in entries:
        entry = str(entry).strip()
        if entry.startswith("file://"):
            out.append(Path(entry[len("file://"):]).expanduser().resolve())
        elif entry.startswith("pkg://"):
            spec = importlib.util.find_spec(entry[len("pkg://"):].replace("/", "."))
            if spec is not None and spec.submodule_search_locations:
                out.extend(Path(p) for p in spec.submodule_search_locations)
        elif entry:
            out.append(Path(entry).expanduser().resolve())
    return out


def searchpath_from_argv(argv: Iterable[str]) -> list[str]:
    """``hydra.searchpath=[a,b]`` of a command line, as a list of entries."""
    for arg in argv:
        if arg.lstrip("+").startswith("hydra.searchpath="):
            value = arg.split("=", 1)[1].strip()
            if value.startswith("[") and value.endswith("]"):
                value = value[1:-1]
            return [v.strip().strip("'\"") for v in value.split(",") if v.strip()]
    return []


def config_dirs(searchpath: Iterable[str] = ()) -> list[Path]:
    return [CONF_DIR, *searchpath_dirs(searchpath)]


def options(group: str, searchpath: Iterable[str] = ()) -> dict[str, Path]:
    """The options of a config group by name, with their YAML file (this suite's first)."""
    found: dict[str, Path] = {}
    for d in config_dirs(searchpath):
        for path in sorted((d / group).glob("*.yaml")):
            found.setdefault(path.stem, path)
    return found


def target_of(path: Path) -> str | None:
    try:
        node = yaml.safe_load(path.read_text()) or {}
    except (OSError, yaml.YAMLError):
        return None
    target = node.get("_target_") if isinstance(node, dict) else None
    return str(target) if target else None


def load_target(target: Any, key: str) -> type:
    """The class a ``_target_`` names; a one-line :class:`ConfigError` if it cannot be imported."""
    if not isinstance(target, str) or "." not in target:
        raise ConfigError(f"{key}._target_: must name a class as module.Class, got {target!r}")
    module_name, _, attr = target.rpartition(".")
    try:
        module = importlib.import_module(module_name)
    except Exception as exc:  # an ImportError, or an error in the user's module
        raise ConfigError(f"{key}._target_: cannot import {module_name!r} ({type(exc).__name__}: "
                          f"{' '.join(str(exc).split())}); is its folder on PYTHONPATH?") from None
    cls = getattr(module, attr, None)
    if not isinstance(cls, type):
        raise ConfigError(f"{key}._target_: {module_name!r} has no class {attr!r}")
    return cls


def system_class(name: str, searchpath: Iterable[str] = ()) -> type:
    """The System subclass of ``conf/system/NAME.yaml``."""
    opts = options("system", searchpath)
    if name not in opts:
        raise ConfigError(f"system: must be one of {', '.join(opts)}; got {name!r}")
    return load_target(target_of(opts[name]), "system")


def get_system(name: str, **params: float) -> Any:
    """A system by its config name with its default parameters (or ``params``)."""
    return system_class(name)(**params)
