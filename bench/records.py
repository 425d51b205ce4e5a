"""Config records: one frozen dataclass per config group is its schema, the one home of its
defaults, its validator and (for the groups named by ``_target_``) its factory.

A record declares its keys as dataclass fields. The annotation gives the type (``float``,
``int``, ``bool``, ``str``, ``Literal[...]``, ``list[int]``, ``dict[str, float]``, ``Any`` for a
matrix, ``X | None``), the default is the key's default, and a field's metadata may add a range
(``positive``, ``nonneg``, ``at_least``, ``one_of``...). :func:`build` turns a mapping of a
composed config into a checked record: unknown keys are refused (with or without Hydra's ``+``),
every value is checked, and the record's own :meth:`Record.check` adds what depends on several
keys. Every failure is a :class:`ConfigError` of one line: ``key: what is allowed, got what``.
"""

from __future__ import annotations

import dataclasses
import functools
import math
import types
import typing
from collections.abc import Iterable, Mapping
from dataclasses import MISSING, dataclass, field, fields
from typing import Any, Literal, TypeVar, get_args, get_origin, get_type_hints


class ConfigError(ValueError):
    """A bad input, reported in one line: ``key: what is allowed, got what``."""


R = TypeVar("R", bound="Record")

# --- field helpers: a default plus the range the validator enforces --------------------------


def setting(default: Any = MISSING, *, gt: float | None = None, ge: float | None = None,
            le: float | None = None, lt: float | None = None, doc: str = "") -> Any:
    """A record field with a default and an optional numeric range (``gt`` > , ``ge`` >=, ...)."""
    meta = {"gt": gt, "ge": ge, "le": le, "lt": lt, "doc": doc}
    if isinstance(default, (list, dict)):
        value = default
        return field(default_factory=lambda: type(value)(value), metadata=meta)
    return field(default=default, metadata=meta)


def positive(default: Any = MISSING, doc: str = "") -> Any:
    return setting(default, gt=0, doc=doc)


def nonneg(default: Any = MISSING, doc: str = "") -> Any:
    return setting(default, ge=0, doc=doc)


def at_least(minimum: int, default: Any = MISSING, doc: str = "") -> Any:
    return setting(default, ge=minimum, doc=doc)


def check_widths(key: str, widths: list[int]) -> None:
    """A list of layer widths (``method.hidden``) must hold at least one: a ConfigError otherwise."""
    if not widths:
        raise ConfigError(f"{key}: must be a non-empty list of widths, got []")


# --- values ----------------------------------------------------------------------------------


def _is_optional(tp: Any) -> tuple[bool, Any]:
    if get_origin(tp) in (typing.Union, types.UnionType):
        args = [a for a in get_args(tp) if a is not type(None)]
        if len(args) < len(get_args(tp)):
            return True, args[0] if len(args) == 1 else typing.Union[tuple(args)]  # noqa: UP007
    return False, tp


def _check_range(key: str, v: float, meta: Mapping[str, Any], what: str) -> None:
    what = f"{what} " if what else ""
    gt, ge, le, lt = (meta.get(k) for k in ("gt", "ge", "le", "lt"))
    if gt is not None and not v > gt:
        raise ConfigError(f"{key}: must be {what}> {_bound(gt)}, got {v!r}")
    if ge is not None and not v >= ge:
        raise ConfigError(f"{key}: must be {what}>= {_bound(ge)}, got {v!r}")
    if lt is not None and not v < lt:
        raise ConfigError(f"{key}: must be {what}< {_bound(lt)}, got {v!r}")
    if le is not None and not v <= le:
        raise ConfigError(f"{key}: must be {what}<= {_bound(le)}, got {v!r}")


def _bound(v: float) -> str:
    """A range's bound as written: an integer's every digit, a float's short form."""
    return str(v) if isinstance(v, int) else f"{v:g}"


def check_value(key: str, value: Any, tp: Any, meta: Mapping[str, Any] | None = None) -> Any:
    """``value`` checked against the annotation ``tp`` (and the range in ``meta``), as a plain
    Python value; a :class:`ConfigError` naming ``key`` otherwise."""
    meta = meta or {}
    optional, tp = _is_optional(tp)
    if value is None:
        if optional or tp is Any:
            return None
        raise ConfigError(f"{key}: must be set, got null")
    origin = get_origin(tp)
    if tp is Any:
        return value
    if tp is bool:
        if not isinstance(value, bool):
            raise ConfigError(f"{key}: must be true or false, got {value!r}")
        return value
    if tp is float:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ConfigError(f"{key}: must be a number, got {value!r}")
        v = float(value)
        if not math.isfinite(v):
            raise ConfigError(f"{key}: must be finite, got {value!r}")
        _check_range(key, v, meta, "")
        return v
    if tp is int:
        if isinstance(value, bool) or not isinstance(value, (int, float)) or (
                isinstance(value, float) and not value.is_integer()):
            raise ConfigError(f"{key}: must be an integer, got {value!r}")
        v = int(value)
        _check_range(key, v, meta, "an integer")
        return v
    if tp is str:
        if not isinstance(value, str):
            raise ConfigError(f"{key}: must be a string, got {value!r}")
        return value
    if origin is Literal:
        allowed = get_args(tp)
        if value not in allowed:
            raise ConfigError(f"{key}: must be one of {', '.join(map(str, allowed))}; got {value!r}")
        return value
    if origin in (list, tuple):
        (item_tp, *_rest) = get_args(tp) or (Any,)
        if not isinstance(value, (list, tuple)):
            raise ConfigError(f"{key}: must be a list, got {value!r}")
        out = [check_value(f"{key}[{i}]", v, item_tp, meta) for i, v in enumerate(value)]
        return out
    if origin is dict:
        _k, item_tp = get_args(tp) or (str, Any)
        if not isinstance(value, Mapping):
            raise ConfigError(f"{key}: must be a mapping, got {value!r}")
        return {str(k): check_value(f"{key}.{k}", v, item_tp, meta) for k, v in value.items()}
    raise TypeError(f"{key}: unsupported annotation {tp!r} in a config record")  # a bug in a record


# --- records ---------------------------------------------------------------------------------


@dataclass(frozen=True)
class Record:
    """Base of every config record (a frozen dataclass; see the module docstring)."""

    def check(self, key: str) -> None:
        """Checks that involve several keys (raise :class:`ConfigError`); default: none."""

    def values(self) -> dict[str, Any]:
        """The record as plain values (the resolved config of its group)."""
        return {f.name: _plain(getattr(self, f.name)) for f in fields(self) if f.init}


def _plain(value: Any) -> Any:
    if dataclasses.is_dataclass(value):
        return {f.name: _plain(getattr(value, f.name)) for f in fields(value)}
    if isinstance(value, (list, tuple)):
        return [_plain(v) for v in value]
    if isinstance(value, dict):
        return {k: _plain(v) for k, v in value.items()}
    if hasattr(value, "tolist"):
        return value.tolist()
    return value


def did_you_mean(name: str, choices: Iterable[str], prefix: str = "") -> str:
    """``" (did you mean PREFIX.a, PREFIX.b?)"`` for the close matches of ``name`` among
    ``choices`` (or "")."""
    import difflib

    close = difflib.get_close_matches(name, list(choices), n=3, cutoff=0.6)
    return f" (did you mean {', '.join(_join(prefix, c) for c in close)}?)" if close else ""


def build(cls: type[R], key: str, values: Mapping[str, Any] | None, *, owner: str = "") -> R:
    """A checked ``cls`` from the mapping of config group ``key`` (defaults for missing keys);
    ``owner`` names the record in the unknown-key message (e.g. the method's name)."""
    values = dict(values or {})
    hints = type_hints(cls)
    known = {f.name: f for f in fields(cls) if f.init}
    unknown = [k for k in values if k not in known]
    if unknown:
        allowed = ", ".join(sorted(known)) or "none"
        where = owner or key or "the top level"
        raise ConfigError(f"{_join(key, unknown[0])}: unknown key of {where}{did_you_mean(unknown[0], known, key)}"
                          f"; allowed: {allowed}")
    kwargs = {}
    for name, f in known.items():
        if name in values:
            kwargs[name] = check_value(_join(key, name), values[name], hints[name], f.metadata)
        elif f.default is MISSING and f.default_factory is MISSING:
            raise ConfigError(f"{_join(key, name)}: must be set")
    record = cls(**kwargs)
    record.check(key)
    return record


@functools.cache
def type_hints(cls: type) -> dict[str, Any]:
    """``typing.get_type_hints(cls)``, once per class (a sweep checks thousands of configs)."""
    return get_type_hints(cls)


def _join(prefix: str, name: str) -> str:
    return f"{prefix}.{name}" if prefix else name


def flatten(prefix: str, values: Mapping[str, Any]) -> dict[str, Any]:
    """``{"a": {"b": 1}, "c": [1, 2]}`` -> ``{"PREFIX.a.b": 1, "PREFIX.c": "[1, 2]"}``: one
    column per leaf setting (lists as their JSON-like text)."""
    out: dict[str, Any] = {}
    for k, v in values.items():
        name = _join(prefix, k)
        if isinstance(v, Mapping):
            out.update(flatten(name, v))
        elif isinstance(v, (list, tuple)):
            out[name] = str(_plain(list(v))).replace(" ", "")
        else:
            out[name] = v
    return out


def schema_of(cls: type[Record], name: str) -> type:
    """A mutable, untyped dataclass with the record's keys and defaults, for Hydra's ConfigStore
    (OmegaConf treats a frozen dataclass as read-only; the types are checked by :func:`build`,
    so that every bad value gets the same one-line message)."""
    spec = []
    for f in fields(cls):
        if not f.init:
            continue
        if f.default_factory is not MISSING:
            spec.append((f.name, Any, field(default_factory=f.default_factory)))
        elif f.default is not MISSING:
            spec.append((f.name, Any, field(default=f.default)))
        else:
            spec.append((f.name, Any, field(default=None)))
    return dataclasses.make_dataclass(name, spec)
