"""``python -m bench.paper``: reproduce the paper's case study from scratch.

Runs the sweeps of ``conf/experiment/fig*.yaml`` through the batched launcher (networks trained
as stacks, both cores), one after another in one process, then collects the tables under ``results/paper/`` (``runs.csv`` in the
runs.csv schema, the ``experiment`` column telling the figures apart; ``sample.csv`` and
``trajectories.csv`` for Figs. 1 and 4), draws the figures (``bench.plot``) and writes
``REPORT.md`` (``bench.report``).
"""

from __future__ import annotations

import argparse
import io
import sys
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pandas as pd

from bench.results import header_for, load

# The sweeps' networks are trained together before any sweep's jobs run (fig1 and fig4 evaluate
# fig3's gamma = 10, seed 0 network), and the jobs of all of them run together.
# The default run: the figures' wm sweeps under the suite's Adam default and under the paper's
# SGD (batch 64), the references and the filter-dimension study.
EXPERIMENTS = ["fig3", "fig3_sgd", "fig1", "fig4", "fig2", "fig2_sgd", "fig2_ref", "fig3_ref", "fig2_nz7"]
# Run once on request (--only fig2_sgd1: plain SGD, batch 1, about a quarter of an hour); its
# rows are collected with the others.
EXTRA_EXPERIMENTS = ["fig2_sgd1"]
ALL_EXPERIMENTS = EXPERIMENTS + EXTRA_EXPERIMENTS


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


def collect(work_dir: Path, out_dir: Path, experiments: list[str]) -> tuple[pd.DataFrame, bool]:
    """The paper's rows (one per run) and the sample / trajectory tables for Figs. 1 and 4; and
    whether ``runs.csv`` was written (False: the same rows as before)."""
    df = load(work_dir)
    df = df[df.experiment.isin(experiments)].copy()
    df = df.sort_values(["experiment", "method", "noise", "test_noise", "gamma", "seed"], kind="stable")
    out_dir.mkdir(parents=True, exist_ok=True)
    written = write_table(df, out_dir / "runs.csv")
    df = load(out_dir / "runs.csv")  # the table as shipped: the report and figures read only it
    fig1 = df[(df.experiment == "fig1") & (df.status == "ok")]
    if len(fig1):
        s = np.load(Path(fig1.run_dir.iloc[0]) / "sample.npz", allow_pickle=False)
        cols = {f"x{i + 1}": s["x"][:, i] for i in range(s["x"].shape[1])}
        cols |= {f"z{i + 1}": s["z"][:, i] for i in range(s["z"].shape[1])}
        pd.DataFrame(cols).to_csv(out_dir / "sample.csv", index=False)
    frames = []
    for _, row in df[(df.experiment == "fig4") & (df.status == "ok")].iterrows():
        e = np.load(Path(row.run_dir) / "estimates.npz", allow_pickle=False)
        k0 = int(e["k_burn"])
        k1 = k0 + int(round(10.0 / (e["t"][1] - e["t"][0])))  # 10 time units, as the paper shows
        part = {"test_noise": row.test_noise, "t": e["t"][k0:k1]}
        for i in range(e["x"].shape[1]):
            part[f"x{i + 1}"] = e["x"][k0:k1, i]
            part[f"x{i + 1}_hat"] = e["x_hat"][k0:k1, i]
        frames.append(pd.DataFrame(part))
    if frames:
        pd.concat(frames).to_csv(out_dir / "trajectories.csv", index=False)
    return df, written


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
    from bench.report import read_timings, write_timings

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


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m bench.paper", description=__doc__.splitlines()[0])
    parser.add_argument("--results-dir", default=str(Path("results") / "paper"),
                        help="where the tables, figures and REPORT.md go (default results/paper)")
    parser.add_argument("--work-dir", default=str(Path("outputs") / "paper"),
                        help="the sweeps' results_dir: run directories and caches (default outputs/paper)")
    parser.add_argument("--only", nargs="*", default=EXPERIMENTS, choices=ALL_EXPERIMENTS, metavar="EXPERIMENT",
                        help=f"experiments to run (default {', '.join(EXPERIMENTS)}; also "
                             f"{', '.join(EXTRA_EXPERIMENTS)})")
    parser.add_argument("--skip-runs", action="store_true", help="only collect, plot and report")
    parser.add_argument("overrides", nargs="*", help="extra Hydra overrides for every sweep")
    args = parser.parse_args(argv)
    overrides = []
    for o in args.overrides:  # results_dir=PATH (Hydra style) redirects the outputs, too
        if o.startswith("results_dir="):
            args.results_dir = o.split("=", 1)[1]
        else:
            overrides.append(o)
    out_dir, work_dir = Path(args.results_dir), Path(args.work_dir)
    start = time.perf_counter()
    seconds, code = ({}, 0) if args.skip_runs else run_sweeps(work_dir, args.only, overrides)
    if code == 2:
        return 2  # a bad input: nothing ran, nothing to collect
    df, written = collect(work_dir, out_dir, ALL_EXPERIMENTS)
    unchanged = not written  # every run was skipped (or repeated a cached failure)
    from bench.plot import figure_tasks
    from bench.pool import Workers
    from bench.report import read_timings, report_body, write_report, write_timings

    with Workers(2) as workers:  # the figures in two processes, the report's claims meanwhile here
        drawn = [workers.submit(task[0], *task[1:]) for task in figure_tasks(out_dir)]
        body = report_body(out_dir, df)
        figures = [p for f in drawn for p in f.result()]
    wall = time.perf_counter() - start
    if args.skip_runs or (unchanged and read_timings(out_dir)):
        timings = read_timings(out_dir)  # the same table as before: its timings are the old ones
    elif set(args.only) != set(EXPERIMENTS):  # a part: its sweeps' times join the earlier ones
        old = read_timings(out_dir)
        write_timings(out_dir, {**{k: v for k, v in old.items() if k != "total"}, **seconds,
                                **({"total": old["total"]} if "total" in old else {})})
        timings = read_timings(out_dir)
    else:  # the default run: its total; the times of the experiments run apart are kept
        old = read_timings(out_dir)
        write_timings(out_dir, {**seconds, "total": wall,
                                **{k: old[k] for k in EXTRA_EXPERIMENTS if k in old and k not in seconds}})
        timings = read_timings(out_dir)  # as written (rounded): the report regenerates from it
    write_report(out_dir, df, timings, body)
    print(f"[paper] {len(df)} rows, {len(figures)} figures, REPORT.md in {out_dir} ({wall:.0f} s)")
    return code


if __name__ == "__main__":
    sys.exit(main())
