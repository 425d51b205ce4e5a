"""What every study shares: its sweeps run as their command lines (:func:`run_sweeps`), its
table written only when it changed (:func:`write_table`), its timings, and the command line of
a study beside the paper's (:func:`run_study`)."""

from __future__ import annotations

import argparse
import io
import sys
import time
from collections.abc import Callable
from pathlib import Path

import pandas as pd

from bench.store.results import header_for, load

TIMINGS = "timings.csv"


def read_timings(out_dir: Path) -> dict[str, float]:
    """The sweeps' wall times that ``bench.studies.paper`` wrote beside the tables (``total`` included)."""
    path = out_dir / TIMINGS
    if not path.exists():
        return {}
    t = pd.read_csv(path)
    return dict(zip(t.sweep, t.seconds.astype(float)))


def write_timings(out_dir: Path, seconds: dict[str, float]) -> None:
    pd.DataFrame({"sweep": list(seconds), "seconds": [round(v, 1) for v in seconds.values()]}).to_csv(
        out_dir / TIMINGS, index=False)


def run_sweeps(work_dir: Path, experiments: list[str], extra: list[str]) -> tuple[dict[str, float], int]:
    """Run each experiment's sweep, one after another, as its command line:
    ``python -m bench.run -m +experiment=NAME hydra/launcher=batched results_dir=WORK_DIR ...``
    (a process of its own: the batched launcher composes and checks every job, trains the
    sweep's networks in stacks, then runs the jobs). A later sweep finds the networks an earlier
    one trained in the fit cache (Figs. 1 and 4 evaluate Fig. 3's). The one-line summary of every
    run goes to ``work_dir/paper.log``; progress and errors to stderr. Returns each sweep's
    seconds and the worst exit code: a bad input (2) stops before the sweep's first run and
    skips the sweeps after it; failed runs (1) do not stop the others."""
    import subprocess

    seconds: dict[str, float] = {}
    worst = 0
    work_dir.mkdir(parents=True, exist_ok=True)
    with open(work_dir / "paper.log", "a") as log:
        for name in experiments:
            argv = ["-m", f"+experiment={name}", "hydra/launcher=batched", f"results_dir={work_dir}",
                    f"hydra.sweep.dir={work_dir}/multirun/{name}", *extra]
            print(f"[sweep] {name}: python -m bench.run {' '.join(argv)}", file=sys.stderr, flush=True)
            start = time.perf_counter()
            code = subprocess.run([sys.executable, "-m", "bench.run", *argv], stdout=log).returncode
            seconds[name] = time.perf_counter() - start
            if code == 2:
                print(f"[sweep] {name}: stopped at a bad input (see the error above)", file=sys.stderr)
                return seconds, 2
            worst = max(worst, code)
            if code != 0:
                print(f"[sweep] {name}: some runs failed (exit {code}); their rows say why", file=sys.stderr)
            print(f"[sweep] {name}: done after {seconds[name]:.1f} s", file=sys.stderr, flush=True)
    return seconds, worst


# Columns that say when and by which commit a row was written, not what it holds.
BOOKKEEPING_COLUMNS = ("created", "code_version")


def write_table(df: pd.DataFrame, path: Path) -> bool:
    """Write a study's table (every setting too), unless the file there holds the same rows but
    for :data:`BOOKKEEPING_COLUMNS`: a rerun that only re-executed runs whose failure is cached
    (they fail again, the same way) leaves the shipped table, and so its timings, as they were.
    Returns whether it wrote."""
    df = df.reset_index(drop=True)
    if path.exists():
        try:
            old = pd.read_csv(path)
        except (OSError, ValueError, pd.errors.ParserError):
            old = None
        if old is not None and list(old.columns) == header_for(list(df.columns)) and len(old) == len(df):
            fresh = pd.read_csv(io.StringIO(df.to_csv(index=False, columns=header_for(list(df.columns)))))
            keep = [c for c in fresh.columns if c not in BOOKKEEPING_COLUMNS]
            if fresh[keep].equals(old[keep]):
                return False
    df.to_csv(path, index=False, columns=header_for(list(df.columns)))
    return True


def run_study(name: str, description: str, experiments: list[str], tags: list[str], sort_by: list[str],
              draw: Callable[[pd.DataFrame, Path], object],
              report: Callable[[Path, pd.DataFrame, dict[str, float]], object],
              argv: list[str] | None = None) -> int:
    """The command line of a study beside the paper's (``python -m bench.NAME``, e.g. qube,
    designs): run ``experiments`` into ``outputs/NAME`` (``--work-dir``), keep the rows tagged
    ``tags`` in ``results/NAME/runs.csv`` (``--results-dir``), ``draw(ok_rows, out_dir)`` the
    figures and ``report(out_dir, rows, timings)`` REPORT.md; a rerun that skips every run keeps
    the old timings. Exit code 2 on a bad input, 1 if a row failed."""
    parser = argparse.ArgumentParser(prog=f"python -m bench.{name}", description=description)
    parser.add_argument("--results-dir", default=str(Path("results") / name))
    parser.add_argument("--work-dir", default=str(Path("outputs") / name))
    parser.add_argument("--skip-runs", action="store_true", help="only collect, plot and report")
    parser.add_argument("overrides", nargs="*", help="extra Hydra overrides for every sweep")
    args = parser.parse_args(argv)


    out_dir, work_dir = Path(args.results_dir), Path(args.work_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    start = time.perf_counter()
    seconds: dict[str, float] = {}
    if not args.skip_runs:
        seconds, code = run_sweeps(work_dir, experiments, args.overrides)
        if code == 2:
            return 2
    table = out_dir / "runs.csv"
    df = load(work_dir)
    unchanged = not write_table(df[df.experiment.isin(tags)].sort_values(sort_by, kind="stable"), table)
    df = load(table)
    ok = df[df.status == "ok"]
    draw(ok, out_dir)
    if not (args.skip_runs or (unchanged and read_timings(out_dir))):
        write_timings(out_dir, {**seconds, "total": time.perf_counter() - start})
    report(out_dir, df, read_timings(out_dir))  # the same table as before: its old timings
    print(f"[{name}] {len(df)} rows ({len(ok)} ok), figures and REPORT.md in {out_dir} "
          f"({time.perf_counter() - start:.0f} s)")
    return 0 if len(ok) == len(df) else 1


