"""``python -m bench.estimate RUN_DIR INPUT.csv [--out OUT.csv]``: apply a run's trained
observer (any method, any system) to a recording of the output.

INPUT has a ``time`` column and the output column(s), named as the system names them
(``System.output_names``: ``y`` for the simulated systems, ``theta`` for qube); the time steps
need not be uniform (the filter holds each sample exactly over its own step, the Kalman filters
predict over it). OUT has ``time`` and one column per state, named as the system names them; a
recorded system's columns are read and written in its device's convention (qube: alpha 0
upright, as in its recordings). If INPUT also holds the state columns, the RMSE of each state
after the run's burn-in (``data.burn_in / data.dt`` samples) is printed, angles as wrapped
differences. Unknown columns are ignored; a missing column, time stamps that are not increasing
and finite, an empty file or a directory that is not a run stop with one line naming the
problem and exit code 2.
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import warnings
from pathlib import Path

import numpy as np
import pandas as pd
from omegaconf import OmegaConf

from bench.config.spec import ConfigError, RunSpec, resolve


class EstimateError(ValueError):
    """A bad input of ``bench.pipeline.estimate`` (one line)."""


def load_run(run_dir: Path) -> tuple[RunSpec, object]:
    """The run's checked spec (from its ``run.yaml``) and its trained observer."""
    path = run_dir / "run.yaml"
    if not path.is_file():
        raise EstimateError(f"{run_dir}: not a run directory (no run.yaml)")
    config = OmegaConf.to_container(OmegaConf.load(path), resolve=True)
    config["results_dir"] = tempfile.gettempdir()  # nothing is written; the run's folder may be gone
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        try:
            spec = resolve(config)
        except ConfigError as exc:
            raise EstimateError(f"{path}: {exc}") from None
    observer = spec.build_observer()
    try:
        observer.load(run_dir)
    except (OSError, ValueError, KeyError) as exc:
        raise EstimateError(f"{run_dir}: the trained observer does not load ({exc})") from None
    return spec, observer


def read_recording(path: Path, outputs: tuple[str, ...]) -> pd.DataFrame:
    try:
        df = pd.read_csv(path)
    except (OSError, pd.errors.EmptyDataError, pd.errors.ParserError) as exc:
        raise EstimateError(f"{path}: cannot read a table ({' '.join(str(exc).split())})") from None
    if df.empty:
        raise EstimateError(f"{path}: no rows")
    for column in ("time", *outputs):
        if column not in df:
            raise EstimateError(f"{path}: no {column!r} column (the run needs time and {', '.join(outputs)})")
        if not np.all(np.isfinite(pd.to_numeric(df[column], errors="coerce"))):
            raise EstimateError(f"{path}: column {column!r} has values that are not finite numbers")
    t = df["time"].to_numpy(float)
    if len(t) < 2 or np.any(np.diff(t) <= 0):
        raise EstimateError(f"{path}: time must increase from row to row")
    return df


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m bench.estimate", description=__doc__.splitlines()[0])
    parser.add_argument("run_dir", help="a run directory (RESULTS_DIR/by_id/RUN_ID)")
    parser.add_argument("input", help="a CSV with time and the output column")
    parser.add_argument("--out", help="where to write the estimates (default: INPUT's name + .estimate.csv)")
    args = parser.parse_args(argv)
    run_dir, path = Path(args.run_dir), Path(args.input)
    try:
        spec, observer = load_run(run_dir)
        system = spec.system
        outputs = system.output_names()
        df = read_recording(path, outputs)
    except EstimateError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    names = system.names()
    t = df["time"].to_numpy(float)
    columns = {c: df[c].to_numpy(float) for c in dict.fromkeys((*outputs, *names)) if c in df}
    if system.recorded:  # the device's convention -> the system's
        columns = system.from_recording(columns)
    y = np.stack([columns[c] for c in outputs], axis=-1)
    x_hat = observer.estimate(t - t[0], (y[:, 0] if len(outputs) == 1 else y)[None])[0]
    out = Path(args.out) if args.out else path.with_suffix(".estimate.csv")
    written = {name: x_hat[:, i] for i, name in enumerate(names)}
    if system.recorded:
        written = system.to_recording(written)
    pd.DataFrame({"time": t, **written}).to_csv(out, index=False)
    print(f"wrote {out} ({len(t)} steps)")
    if all(name in columns for name in names):
        k = int(round(spec.data.burn_in / spec.data.dt))
        err = system.state_error(x_hat[k:], np.stack([columns[n] for n in names], axis=-1)[k:])
        per_state = np.sqrt(np.mean(err ** 2, axis=0))
        total = float(np.sqrt(np.mean(np.sum(err ** 2, axis=1))))
        print(" ".join(f"rmse_{n}={v:.6g}" for n, v in zip(names, per_state)) + f" test_rmse={total:.6g} "
              f"(after the burn-in of {spec.data.burn_in:g})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
