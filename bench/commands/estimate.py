"""``python -m bench.estimate RUN_DIR INPUT.csv [--out OUT.csv]``: apply a run's trained
observer to a recording of the output (:mod:`bench.pipeline.estimate` says what is read and checked)."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np
import pandas as pd

from bench.data.simulate import BLOW_UP
from bench.pipeline.estimate import EstimateError, load_run, read_recording
from bench.pipeline.metrics import estimate


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog="python -m bench.estimate", formatter_class=argparse.RawDescriptionHelpFormatter,
        description="Apply a run's trained observer (any method, any system) to a recording of the output: "
                    "a CSV with time and the output column(s) in (and a system's input columns, u or u1..um "
                    "as its class names them), the estimated states out; with the state columns present, "
                    "the RMSE of each state after the burn-in is printed.",
        epilog="""examples:
  python -m bench.estimate outputs/by_id/RUN_ID recording.csv
  python -m bench.estimate outputs/by_id/RUN_ID recording.csv --out estimates.csv
  python -m bench.estimate outputs/by_id/RUN_ID data.csv --searchpath examples/conf   # your own system

docs: docs/estimate.md""")
    parser.add_argument("run_dir", help="a run directory (RESULTS_DIR/by_id/RUN_ID)")
    parser.add_argument("input", help="a CSV with time and the output column")
    parser.add_argument("--out", help="where to write the estimates (default: INPUT's name + .estimate.csv)")
    parser.add_argument("--searchpath", action="append", default=[], metavar="DIR",
                        help="a config folder of your own systems or methods (as hydra.searchpath; repeatable)")
    parser.add_argument("--burn-in", type=float, metavar="SECONDS",
                        help="time not scored at the start (default: the run's data.burn_in)")
    parser.add_argument("--allow-nonfinite", action="store_true",
                        help="write estimates even where they are not finite (the output says how many)")
    args = parser.parse_args(argv)
    run_dir, path = Path(args.run_dir), Path(args.input)
    out = Path(args.out) if args.out else path.with_suffix(".estimate.csv")
    try:
        if out.is_dir():
            raise EstimateError(f"--out {out}: a folder; give a file name")
        if not out.parent.is_dir():
            raise EstimateError(f"--out {out}: its folder {out.parent} does not exist")
        if out.exists() and path.exists() and out.samefile(path):
            raise EstimateError(f"--out {out}: the recording itself; give another file name")
        if args.burn_in is not None and not (np.isfinite(args.burn_in) and args.burn_in >= 0):
            raise EstimateError(f"--burn-in: must be a finite number of seconds >= 0, got {args.burn_in}")
        spec, observer = load_run(run_dir, args.searchpath)
        system = spec.system
        outputs = system.output_names()
        # The input columns: needed by a run trained with an input; for one trained without, read if
        # present (e.g. the EKF's model driven by them), else the zero input.
        needed = system.inputs if spec.input.name != "zero" else ()
        df = read_recording(path, (*outputs, *needed), (*system.names(), *system.inputs))
    except EstimateError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    names = system.names()
    t = df["time"].to_numpy(float)
    columns = {c: df[c].to_numpy(float) for c in dict.fromkeys((*outputs, *names)) if c in df}
    if system.recorded:  # the device's convention -> the system's
        columns = system.from_recording(columns)
    y = np.stack([columns[c] for c in outputs], axis=-1)
    present = system.inputs and all(c in df for c in system.inputs)
    u = np.stack([df[c].to_numpy(float) for c in system.inputs], axis=-1)[None] if present else None
    with np.errstate(all="ignore"):
        x_hat = estimate(observer, t - t[0], (y[:, 0] if len(outputs) == 1 else y)[None], u)[0]
    with np.errstate(invalid="ignore"):  # beyond the simulations' own blow-up threshold: not a state
        bad = int((~(np.isfinite(x_hat) & (np.abs(x_hat) <= BLOW_UP)).all(axis=1)).sum())
    if bad and not args.allow_nonfinite:
        print(f"error: {path}: the estimates are not finite or beyond {BLOW_UP:g} at {bad} of {len(t)} steps "
              f"(an input far outside what the observer was trained on?); nothing written "
              f"(--allow-nonfinite writes them)", file=sys.stderr)
        return 1
    written = {name: x_hat[:, i] for i, name in enumerate(names)}
    if system.recorded:
        written = system.to_recording(written)
    pd.DataFrame({"time": t, **written}).to_csv(out, index=False)
    print(f"wrote {out} ({len(t)} steps" + (f"; {bad} of them not finite or beyond {BLOW_UP:g})" if bad else ")"))
    burn_in = spec.data.burn_in if args.burn_in is None else args.burn_in
    k = int(np.searchsorted(t - t[0], burn_in - 1e-9))  # the first sample at or after the burn-in
    if all(name in columns for name in names) and k >= len(t):
        print(f"no RMSE: the recording ({t[-1] - t[0]:g} s) is not longer than the burn-in of {burn_in:g}")
    elif all(name in columns for name in names):
        err = system.state_error(x_hat[k:], np.stack([columns[n] for n in names], axis=-1)[k:])
        with np.errstate(all="ignore"):  # --allow-nonfinite: inf, said above
            per_state = np.sqrt(np.mean(err ** 2, axis=0))
            total = float(np.sqrt(np.mean(np.sum(err ** 2, axis=1))))
        print(" ".join(f"rmse_{n}={v:.6g}" for n, v in zip(names, per_state)) + f" test_rmse={total:.6g} "
              f"(after the burn-in of {burn_in:g})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
