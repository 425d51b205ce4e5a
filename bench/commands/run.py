"""The Hydra entry point of ``python -m bench.run system=lorenz method=wm gamma=10``.

One run: validate the config (nothing happens before it passes) -> data -> fit -> evaluate ->
one row appended to ``${results_dir}/runs.csv``; the run directory keeps ``.hydra/``,
``metrics.json``, the trained model and (neural methods) ``weights.npz``.
"""

from __future__ import annotations

import os
import sys
import warnings
from pathlib import Path
from typing import Any

import hydra
import numpy as np
from hydra.core.hydra_config import HydraConfig
from hydra.experimental.callback import Callback
from hydra.types import RunMode
from omegaconf import DictConfig, OmegaConf

import bench.config.schema  # noqa: F401 - registers the structured-config schema
from bench.config.identity import run_id
from bench.config.registry import CONF_DIR, options, searchpath_from_argv
from bench.config.spec import ConfigError, RunSpec, hydra_error_line, resolve
from bench.data.kkl import NZWarning
from bench.records import did_you_mean
from bench.stages import stage
from bench.store.results import TABLE_NAME, ResultsFormatError, append_row, ok_run_ids

GROUPS = ("system", "method", "train")
BY_ID = "by_id"


def summary(row: dict[str, Any], swept: list[str] | None = None, link: Path | None = None) -> str:
    """The one-line summary of a run: what ran (with the keys its sweep varies), its numbers,
    and where its directory is."""
    def fmt(key: str) -> str:
        v = row.get(key)
        return f"{key}={v:.4g}" if isinstance(v, float) else f"{key}=-"

    shown = ["gamma", "weight", "noise", "test_noise", "seed"]
    parts = [f"{k}={_short(row[k])}" for k in shown if row.get(k) is not None]
    parts += [f"{k}={_short(row[k])}" for k in (swept or []) if k not in shown and row.get(k) is not None]
    exact = f" {fmt('lip_exact')}" if row.get("lip_exact") is not None else ""
    fit = "fit=cached" if row.get("fit_cached") else f"fit={row.get('fit_seconds') or 0:.1f}s"
    return (f"[{row['status']}] {row['system']} {row['method']} {' '.join(parts)}: {fmt('train_mse')} "
            f"{fmt('val_mse')} {fmt('test_rmse')} {fmt('lip_sdp')}{exact} {fit} "
            f"-> {row['run_id']} {link or row['run_dir']}")


def _short(v: Any) -> str:
    return f"{v:g}" if isinstance(v, float) else str(v)


def swept_keys(overrides: list[str]) -> list[str]:
    """The row columns that a job's sweep overrides set (``method.q=1e-4`` -> ``method.q``)."""
    from bench.pipeline.execute import LEGACY_COLUMNS

    keys = []
    for o in overrides:
        key = o.split("=", 1)[0].lstrip("+~")
        if key.startswith("hydra") or key in GROUPS or key == "experiment":
            continue
        keys.append(LEGACY_COLUMNS.get(key, key))
    return keys


def not_applying(spec: RunSpec, overrides: list[str]) -> list[str]:
    """The top-level keys a job sets that its method does not read (``gamma`` for mlp or the
    Kalman filters): they do not change the run, so jobs that differ only in them are one run."""
    keys = {o.split("=", 1)[0].lstrip("+~") for o in overrides}
    return [k for k in ("gamma", "weight") if k in keys and getattr(spec.method, k, None) is None]


def link_run_dir(spec: RunSpec, rid: str, run_dir: Path) -> Path:
    """``${results_dir}/by_id/RUN_ID`` -> the run's directory (replaced atomically when the run
    is redone), so that a row's run_id leads to its directory without a lookup."""
    link = spec.results_dir / BY_ID / rid
    link.parent.mkdir(parents=True, exist_ok=True)
    tmp = link.with_name(f".{rid}.{os.getpid()}.tmp")
    if tmp.is_symlink() or tmp.exists():
        tmp.unlink()
    os.symlink(os.path.relpath(run_dir.resolve(), link.parent.resolve()), tmp)
    os.replace(tmp, link)
    return link


@hydra.main(config_path=str(CONF_DIR), config_name="config", version_base="1.3")
def task(cfg: DictConfig) -> float:
    """One run; returns its validation loss (``val_mse``; NaN for a failed run), the value a
    tuning sweeper (``hydra/sweeper=optuna``) minimizes."""
    with stage("job"):
        return run_task(cfg)


def run_task(cfg: DictConfig) -> float:
    hc = HydraConfig.get()
    multirun = hc.mode == RunMode.MULTIRUN
    with warnings.catch_warnings(record=True) as caught:
        try:
            spec = resolve(cfg)
        except ConfigError as exc:
            print(f"error: {exc}", file=sys.stderr)
            sys.exit(2)
    if not multirun or hc.job.num == 0:  # once per sweep, not once per job
        for w in caught:  # (the filter size's is a note: the paper's own default is below 2n + 1)
            kind = "note" if issubclass(w.category, NZWarning) else "warning"
            print(f"{kind}: {w.message}", file=sys.stderr)
    run_dir = Path(hc.runtime.output_dir)
    rid = run_id(spec)
    table = spec.results_dir / TABLE_NAME
    try:
        done = ok_run_ids(table)
    except ResultsFormatError as exc:  # a table this run cannot append to: nothing is written
        print(f"error: {exc}", file=sys.stderr)
        sys.exit(2)
    missing = [name for wanted, name in ((spec.run.save_estimates, "estimates.csv"), (spec.run.save_sample, "sample.npz"))
               if wanted and not (spec.results_dir / BY_ID / rid / name).exists()]
    if not spec.force and rid in done and missing:  # the same run, asked for files it did not keep
        print(f"[redo] {spec.system.name} {spec.method_name} seed={spec.seed}: run {rid} has an ok row but no "
              f"{' or '.join(missing)}; running it again to save them")
    elif not spec.force and rid in done:
        unused = not_applying(spec, list(hc.overrides.task))
        why = (f"{', '.join(unused)} does not apply to {spec.method_name}: the same run as one already done"
               if unused else "already has an ok row")
        print(f"[skip] {spec.system.name} {spec.method_name} seed={spec.seed}: run {rid} {why} in {table} "
              f"(force=true redoes it)")
        return done[rid]
    import torch  # here: a sweep checks its configs and starts its simulations before torch's import

    from bench.pipeline.execute import base_row, execute

    torch.set_num_threads(spec.run.threads)
    np.seterr(all="ignore")
    write_yaml(spec.resolved(), run_dir / "run.yaml")
    row = execute(spec, run_dir, base_row(spec, rid, run_dir))
    try:
        append_row(table, row)
        link = link_run_dir(spec, rid, run_dir)
    except OSError as exc:  # a full disk, a folder gone: the table is as it was; the run says why
        record_unwritten(run_dir, row, f"failed:append: {exc}")
        print(f"error: {table}: the row of run {rid} was not written ({exc}); its results stay in "
              f"{run_dir}", file=sys.stderr)
        sys.exit(1)
    swept = swept_keys(list(hc.overrides.task)) if not multirun else sweep_keys(hc)
    print(summary(row, swept, link))
    if row["status"] != "ok":
        if multirun:
            with open(Path(hc.sweep.dir) / "failed_runs.txt", "a") as fh:
                fh.write(f"{rid} {row['status']} {run_dir}\n")
        else:
            sys.exit(1)
    return objective(row)


def record_unwritten(run_dir: Path, row: dict[str, Any], why: str) -> None:
    """A run whose row could not be appended: its ``metrics.json`` gets status ``why`` (its
    numbers are kept there) and the row it would have written, so nothing is lost."""
    import json

    path = run_dir / "metrics.json"
    try:
        metrics = json.loads(path.read_text()) if path.is_file() else {}
        metrics.update(status=why, unwritten_row=row)
        path.write_text(json.dumps(metrics, indent=1, default=str))
    except (OSError, ValueError):
        pass  # the same disk is full: the error line above still says where the results are


def write_yaml(config: dict[str, Any], path: Path) -> None:
    """A run's resolved config as YAML (tuples as lists), by PyYAML's safe emitter (libyaml's
    where PyYAML has it): the text ``OmegaConf.save`` writes for the same plain data, without
    building an OmegaConf tree."""
    import yaml

    def plain(v: Any) -> Any:
        if isinstance(v, dict):
            return {str(k): plain(x) for k, x in v.items()}
        if isinstance(v, (list, tuple)):
            return [plain(x) for x in v]
        return v

    dumper = getattr(yaml, "CSafeDumper", yaml.SafeDumper)
    path.write_text(yaml.dump(plain(config), Dumper=dumper, sort_keys=False, default_flow_style=False,
                              allow_unicode=True), encoding="utf-8")


def objective(row: dict[str, Any]) -> float:
    v = row.get("val_mse")
    return float(v) if row.get("status") == "ok" and v is not None else float("nan")


_SWEEP_KEYS: dict[str, list[str]] = {}


def sweep_keys(hc: Any) -> list[str]:
    """The keys a multirun varies (its experiment file's ``hydra.sweeper.params`` and the
    command line's sweeps, read once per sweep from its ``multirun.yaml``)."""
    sweep_dir = str(hc.sweep.dir)
    if sweep_dir not in _SWEEP_KEYS:
        from hydra.core.override_parser.overrides_parser import OverridesParser

        args = [f"{k}={v}" for k, v in (hc.sweeper.get("params") or {}).items()]
        try:
            master = OmegaConf.load(Path(sweep_dir) / "multirun.yaml")
            args += list(master.hydra.overrides.task)
        except Exception:  # a launcher without the file: the experiment's keys only
            pass
        try:
            parsed = OverridesParser.create().parse_overrides(args)
            keys = [o.get_key_element() for o in parsed if o.is_sweep_override()]
        except Exception:
            keys = []
        _SWEEP_KEYS[sweep_dir] = swept_keys([f"{k}=" for k in dict.fromkeys(keys)])
    return _SWEEP_KEYS[sweep_dir]


# The files a run writes into its folder (hydra.run.dir).
RUN_FILES = ("run.yaml", "metrics.json", "weights.npz", "model.pt", "kalman.npz", "input_gain.npz")

# Hydra's flags of which one at a time (the flag -> its mode).
MODE_FLAGS = {"-m": "-m", "--multirun": "-m", "--cfg": "--cfg", "-c": "--cfg", "--info": "--info", "-i": "--info"}

# Hydra's keys composed before a run starts, for one-line errors (the others are Hydra's run-time
# keys): its groups and the launcher's and sweeper's settings, which compose with Hydra's own
# config, and the search path, which does not need it.
HYDRA_CONFIG_KEYS = ("hydra/", "hydra.launcher.", "hydra.sweeper.")
HYDRA_CHECKED = ("hydra.searchpath", *HYDRA_CONFIG_KEYS)


def check_group_choices(argv: list[str]) -> None:
    """One-line errors for an unknown config-group choice (Hydra's own message spans lines),
    naming every allowed value, those of ``hydra.searchpath`` folders too."""
    searchpath = searchpath_from_argv(argv)
    for arg in argv:
        if arg.startswith("-") or "=" not in arg:
            continue
        key, value = arg.split("=", 1)
        if key == "experiment":  # a config group and a column at once: Hydra reads experiment=V as the group
            files = sorted(options("experiment", searchpath))
            what = (f"{value!r} is an experiment file: add it with +experiment={value}" if value in files else
                    f"the column is set by an experiment file (+experiment=NAME: {', '.join(files)}); "
                    f"to label runs from the command line, use tag={value}")
            print(f"error: experiment: {what}", file=sys.stderr)
            sys.exit(2)
        key = key.lstrip("+~")
        if key in GROUPS:
            allowed = sorted(options(key, searchpath))
            for choice in value.split(","):
                if choice and choice not in allowed:
                    print(f"error: {key}: must be one of {', '.join(allowed)}; got {choice!r}"
                          f"{did_you_mean(choice, allowed)}", file=sys.stderr)
                    sys.exit(2)


def check_output_dirs(args: list[str]) -> None:
    """``hydra.run.dir`` / ``hydra.sweep.dir`` given as plain paths must be folders a run can
    write (Hydra would fail with a traceback after composing); one line and exit 2 otherwise."""
    from bench.store.paths import ensure_writable_folder

    for arg in args:
        key, _, value = arg.lstrip("+").partition("=")
        if key not in ("hydra.run.dir", "hydra.sweep.dir") or not value or "${" in value or "," in value:
            continue
        try:
            ensure_writable_folder(value)
        except OSError as exc:
            print(f"error: {key}: must be a writable folder, got {value!r} ({exc.strerror})", file=sys.stderr)
            sys.exit(2)
        blocked = [name for name in RUN_FILES if (Path(value) / name).is_dir()]
        if key == "hydra.run.dir" and blocked:
            print(f"error: {key}: {value}/{blocked[0]} is a folder, where the run writes its file "
                  f"{blocked[0]}; give another folder", file=sys.stderr)
            sys.exit(2)


def validate_argv(argv: list[str]) -> None:
    """Compose and check the run a command line asks for before it starts; a bad input ends
    the process with one line and exit code 2. A sweep's every job (the command line's and its
    experiment file's) is checked by the sweeper (``hydra/sweeper=kkl``) before the first runs,
    whatever the launcher; here its first combination is composed, for Hydra's own errors."""
    from hydra import compose, initialize_config_dir
    from hydra.core.override_parser.overrides_parser import OverridesParser
    from hydra.errors import HydraException
    from omegaconf.errors import OmegaConfBaseException

    modes = [a for a in argv if a in MODE_FLAGS]
    if len({MODE_FLAGS[a] for a in modes}) > 1:
        print(f"error: {' and '.join(dict.fromkeys(modes))}: one mode at a time (--cfg and --info print the "
              "config of one run and run nothing: drop -m to see the first job's)", file=sys.stderr)
        sys.exit(2)
    if any(a in ("--cfg", "-c", "--help", "-h", "--hydra-help", "--info", "-i", "--shell-completion",
                 "-sc", "--config-dir", "-cd", "--config-path", "-cp", "--config-name", "-cn",
                 "--experimental-rerun") for a in argv):
        return  # Hydra's own informational / redirected modes
    check_group_choices(argv)
    args = [a for a in argv if not a.startswith("-")]
    check_output_dirs(args)
    try:
        parsed = OverridesParser.create().parse_overrides(args)
    except HydraException as exc:
        print(f"error: {' '.join(str(exc).split())}", file=sys.stderr)
        sys.exit(2)
    multirun = any(a in ("-m", "--multirun") for a in argv)
    first = []
    for o in parsed:
        if o.is_sweep_override() and not multirun and not o.key_or_group.startswith("hydra"):
            print(f"error: {o.get_key_element()}: several values ({o.input_line.split('=', 1)[1]}) "
                  "sweep only in a multirun (-m)", file=sys.stderr)
            sys.exit(2)
        if o.key_or_group.startswith("hydra") and not o.key_or_group.startswith(HYDRA_CHECKED):
            continue  # Hydra's own run-time keys; its groups and plugins' keys are composed, for their errors
        if o.is_sweep_override():
            values = list(o.sweep_string_iterator()) if o.is_discrete_sweep() else []
            if values:
                first.append(f"{o.get_key_element()}={values[0]}")
        else:
            first.append(o.input_line)
    with initialize_config_dir(config_dir=str(CONF_DIR), version_base="1.3"):
        try:
            cfg = compose(config_name="config", overrides=first,
                          return_hydra_config=any(o.lstrip("+~").startswith(HYDRA_CONFIG_KEYS) for o in first))
        except (HydraException, OmegaConfBaseException) as exc:
            print(f"error: {hydra_error_line(exc)}", file=sys.stderr)
            sys.exit(2)
        except (ValueError, TypeError) as exc:  # Hydra's own checks of an override's form
            print(f"error: {' '.join(str(exc).split())}", file=sys.stderr)
            sys.exit(2)
        if any(o.is_sweep_override() for o in parsed):
            return  # the sweeper checks every job
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                resolve(cfg)
        except ConfigError as exc:
            print(f"error: {exc}", file=sys.stderr)
            sys.exit(2)


class SweepFailureReport(Callback):
    """At the end of a multirun: say how many runs failed and exit non-zero if any did."""

    def on_multirun_end(self, config: DictConfig, **kwargs: Any) -> None:
        path = Path(config.hydra.sweep.dir) / "failed_runs.txt"
        if path.exists():
            lines = [line for line in path.read_text().splitlines() if line.strip()]
            if lines:
                print(f"{len(lines)} run(s) of this sweep failed; see {path}", file=sys.stderr)
                sys.exit(1)


def cli() -> None:
    validate_argv(sys.argv[1:])
    task()


if __name__ == "__main__":
    cli()
