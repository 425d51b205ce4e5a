"""``python -m bench.estimate RUN_DIR INPUT.csv [--out OUT.csv]``: apply a run's trained
observer (any method, any system) to a recording of the output.

INPUT has a ``time`` column and the output column(s), named as the system names them
(``System.output_names``: ``y`` for the simulated systems, ``theta`` for qube); the time steps
need not be uniform (the filter holds each sample exactly over its own step, the Kalman filters
predict over it). OUT has ``time`` and one column per state, named as the system names them; a
recorded system's columns are read and written in its device's convention (qube: alpha 0
upright, as in its recordings). If INPUT also holds the state columns, the RMSE of each state
after a burn-in (``--burn-in`` seconds; default the run's ``data.burn_in``) is printed, angles
as wrapped differences. Unknown columns are ignored; a missing, duplicated or boolean column, values or
time stamps that are not finite (or time that does not increase), an empty or unreadable file,
an observer whose shapes do not fit the run's system and a directory that is not a run stop with
one line naming the problem and exit code 2. Estimates that are not finite, or beyond the
simulations' blow-up threshold (1e6), stop it too, unless ``--allow-nonfinite`` (then the output
says how many).

Nothing in a run directory is executed: ``run.yaml`` is read as plain YAML (bounded size, no
aliases, no interpolation), and the system and method it names must be options of the suite's
config groups or of a folder the user names with ``--searchpath``; only then are they built.
"""

from __future__ import annotations

import tempfile
import warnings
from pathlib import Path

import numpy as np
import pandas as pd
import yaml

from bench.config.registry import options, target_of
from bench.config.spec import ConfigError, RunSpec, resolve

MAX_RUN_YAML = 1 << 20  # bytes: a run's resolved config is a few kB
MAX_ARCHIVE = 256 << 20  # bytes, unpacked: a trained observer's arrays (the largest network is ~1 MB)


class EstimateError(ValueError):
    """A bad input of ``bench.pipeline.estimate`` (one line)."""


def read_run_yaml(path: Path) -> dict:
    """A run's ``run.yaml`` as plain data: UTF-8, at most :data:`MAX_RUN_YAML` bytes, safe
    YAML without anchors or aliases (no expansion blow-up), a mapping, no ``${...}``
    interpolation anywhere (a run's config is written resolved)."""
    if not path.is_file():
        raise EstimateError(f"{path.parent}: not a run directory (no run.yaml)")
    if path.stat().st_size > MAX_RUN_YAML:
        raise EstimateError(f"{path}: larger than {MAX_RUN_YAML} bytes; not a run's config")
    try:
        text = path.read_bytes().decode("utf-8")
        if any(isinstance(e, (yaml.AliasEvent,)) or getattr(e, "anchor", None) for e in yaml.parse(text)):
            raise EstimateError(f"{path}: YAML anchors and aliases are not allowed in a run's config")
        config = yaml.safe_load(text)
    except UnicodeDecodeError:
        raise EstimateError(f"{path}: not UTF-8 text") from None
    except yaml.YAMLError as exc:
        raise EstimateError(f"{path}: not valid YAML ({' '.join(str(exc).split())[:200]})") from None
    if not isinstance(config, dict):
        raise EstimateError(f"{path}: must be a mapping of config keys, got {type(config).__name__}")
    for where, value in _leaves(config):
        if isinstance(value, str) and "${" in value:
            raise EstimateError(f"{path}: {where}: interpolations (${{...}}) are not allowed in a run's config")
    return config


def _leaves(node: object, where: str = "") -> list[tuple[str, object]]:
    if isinstance(node, dict):
        return [leaf for k, v in node.items() for leaf in _leaves(v, f"{where}.{k}" if where else str(k))]
    if isinstance(node, list):
        return [leaf for i, v in enumerate(node) for leaf in _leaves(v, f"{where}[{i}]")]
    return [(where, node)]


def check_targets(config: dict, path: Path, searchpath: list[str]) -> None:
    """Every ``_target_`` in the config must be one that an option of the suite's config
    groups (or of the ``searchpath`` folders) names: checked before anything is imported."""
    known = {t for group in ("system", "method", "input", "test_input") for opt in options(group, searchpath).values()
             if (t := target_of(opt))}
    for where, value in _leaves(config):
        if where.endswith("_target_") and value not in known:
            raise EstimateError(f"{path}: {where}: {value!r} is not a system, method or input of the suite "
                                f"or of a --searchpath folder; nothing was imported")


def load_run(run_dir: Path, searchpath: list[str] | None = None) -> tuple[RunSpec, object]:
    """The run's checked spec (from its ``run.yaml``) and its trained observer."""
    path = run_dir / "run.yaml"
    config = read_run_yaml(path)
    check_targets(config, path, searchpath or [])
    config["results_dir"] = tempfile.gettempdir()  # nothing is written; the run's folder may be gone
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        try:
            spec = resolve(config)
        except ConfigError as exc:
            raise EstimateError(f"{path}: {exc}") from None
        except (TypeError, ValueError, AttributeError) as exc:
            raise EstimateError(f"{path}: not a run's config ({' '.join(str(exc).split())})") from None
    observer = spec.build_observer()
    check_archives(run_dir)
    try:
        observer.load(run_dir)
    except Exception as exc:  # noqa: BLE001 - torch's and numpy's readers raise many types for a bad file
        detail = " ".join(str(exc).split())[:200]
        raise EstimateError(f"{run_dir}: the trained observer does not load ({type(exc).__name__}: {detail})") from None
    check_shapes(spec, observer, run_dir)
    return spec, observer


def check_archives(run_dir: Path) -> None:
    """The run's archives (``*.npz``, ``model.pt``: zip files) before anything unpacks them: at
    most :data:`MAX_ARCHIVE` bytes unpacked, as their directory declares (a reader stops there),
    and every ``.npz`` array real numbers (no complex part dropped, no object)."""
    from bench.store.archive import unpacked_bytes

    for path in sorted([*run_dir.glob("*.npz"), run_dir / "model.pt"]):
        if not path.is_file():
            continue
        size = unpacked_bytes(path)
        if size is None:
            raise EstimateError(f"{path}: not a readable archive")
        if size > MAX_ARCHIVE:
            raise EstimateError(f"{path}: unpacks to {size} bytes, more than the {MAX_ARCHIVE} a trained "
                                "observer takes; not read")
        if path.suffix != ".npz":
            continue
        try:
            with np.load(path, allow_pickle=False) as arrays:
                kinds = {name: arrays[name].dtype.kind for name in arrays.files}
        except Exception as exc:  # noqa: BLE001 - numpy raises several types for a bad member
            raise EstimateError(f"{path}: not a readable .npz file ({type(exc).__name__})") from None
        bad = sorted(name for name, kind in kinds.items() if kind not in "biuf")
        if bad:
            raise EstimateError(f"{path}: array(s) {', '.join(bad)} are not real numbers")


def check_shapes(spec: RunSpec, observer: object, run_dir: Path) -> None:
    """The trained observer fits the run's system: a network takes n_z inputs and gives one
    output per state; a Kalman filter's x0 is (n,) and P0 (n, n), both finite."""
    n, n_z = spec.system.n, spec.kkl.n_z
    weights = getattr(observer, "weights", None)
    if weights:
        if weights[0][0].shape[1] != n_z:
            raise EstimateError(f"{run_dir}/weights.npz: W0 takes {weights[0][0].shape[1]} inputs; "
                                f"the run's filter has n_z = {n_z}")
        if weights[-1][0].shape[0] != n:
            raise EstimateError(f"{run_dir}/weights.npz: the network gives {weights[-1][0].shape[0]} "
                                f"outputs; the run's system has {n} states")
        if not all(np.isfinite(W).all() and np.isfinite(b).all() for W, b in weights):
            raise EstimateError(f"{run_dir}/weights.npz: weights that are not finite")
    x0, P0 = getattr(observer, "x0", None), getattr(observer, "P0", None)
    if x0 is not None or P0 is not None:
        x0, P0 = np.asarray(x0, float), np.asarray(P0, float)
        if x0.shape != (n,) or P0.shape != (n, n):
            raise EstimateError(f"{run_dir}/kalman.npz: x0 {x0.shape} and P0 {P0.shape}; the run's "
                                f"system needs ({n},) and ({n}, {n})")
        if not (np.isfinite(x0).all() and np.isfinite(P0).all()):
            raise EstimateError(f"{run_dir}/kalman.npz: x0 or P0 is not finite")


def read_recording(path: Path, outputs: tuple[str, ...], states: tuple[str, ...] = ()) -> pd.DataFrame:
    """The recording's table, checked: the time and output columns present once each, every
    value of them (and of any state column) a finite number, not a boolean."""
    import csv
    from collections import Counter

    if Path(path).exists() and not Path(path).is_dir() and not Path(path).is_file():
        raise EstimateError(f"{path}: not a regular file (a device or a pipe has no end to read to)")
    try:  # (utf-8-sig: a byte-order mark is not part of the first column's name)
        with open(path, newline="", encoding="utf-8-sig") as fh:
            header = next(csv.reader(fh), [])
        df = pd.read_csv(path, encoding="utf-8-sig")
    except UnicodeDecodeError:
        raise EstimateError(f"{path}: not UTF-8 text") from None
    except IsADirectoryError:
        raise EstimateError(f"{path}: a folder, not a CSV file") from None
    except (OSError, pd.errors.EmptyDataError, pd.errors.ParserError) as exc:
        raise EstimateError(f"{path}: cannot read a table ({' '.join(str(exc).split())})") from None
    if df.empty:
        raise EstimateError(f"{path}: no rows")
    dup = sorted(c for c, n in Counter(header).items() if n > 1)
    if dup:
        raise EstimateError(f"{path}: column(s) {', '.join(map(repr, dup))} appear more than once")
    for column in ("time", *outputs, *(c for c in states if c in df)):
        if column not in df:
            raise EstimateError(f"{path}: no {column!r} column (the run needs time and {', '.join(outputs)}; "
                                "a run trained with an input also its input columns)")
        if df[column].dtype == bool or df[column].astype(str).isin(["True", "False"]).any():
            raise EstimateError(f"{path}: column {column!r} holds booleans, not numbers")
        if not np.all(np.isfinite(pd.to_numeric(df[column], errors="coerce"))):
            raise EstimateError(f"{path}: column {column!r} has values that are not finite numbers")
    t = df["time"].to_numpy(float)
    if len(t) < 2 or np.any(np.diff(t) <= 0):
        raise EstimateError(f"{path}: time must increase from row to row")
    return df
