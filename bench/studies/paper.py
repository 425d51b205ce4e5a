"""``python -m bench.paper``: reproduce the paper's case study from scratch.

Runs the sweeps of ``conf/experiment/fig*.yaml`` through the batched launcher (networks trained
as stacks, both cores), one after another in one process, then collects the tables under ``results/paper/`` (``runs.csv`` in the
runs.csv schema, the ``experiment`` column telling the figures apart; ``sample.csv`` and
``trajectories.csv`` for Figs. 1 and 4), draws the figures (``bench.studies.plot``) and writes
``REPORT.md`` (``bench.studies.report``).
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

import numpy as np
import pandas as pd

from bench.help import command_parser
from bench.store.results import load
from bench.studies.study import (
    COLLECT_ERRORS,
    NotWritten,
    check_partial,
    collect_error,
    merge_into,
    run_sweeps,
    write_table,
)

# What the figures' workers need (not torch: their server starts in a second)
FIGURE_PRELOAD = ["matplotlib.pyplot", "pandas", "bench.studies.plot"]

# The sweeps' networks are trained together before any sweep's jobs run (fig1 and fig4 evaluate
# fig3's gamma = 10, seed 0 network), and the jobs of all of them run together.
# The default run: the figures' wm sweeps under the suite's Adam default and under the paper's
# SGD (batch 64), the references (the filters told the test noise, and told only the training
# noise), the filter-dimension study and the initialization variant at gamma = 1000.
EXPERIMENTS = ["fig3", "fig3_sgd", "fig1", "fig4", "fig2", "fig2_sgd", "fig2_ref", "fig3_ref", "fig3_ref_honest",
               "fig2_nz7", "fig2_sgd_init", "fig3_sgd_init"]
# Run once on request (--only fig2_sgd1: plain SGD, batch 1, about a quarter of an hour); its
# rows are collected with the others.
EXTRA_EXPERIMENTS = ["fig2_sgd1"]
ALL_EXPERIMENTS = EXPERIMENTS + EXTRA_EXPERIMENTS


def collect(work_dir: Path, out_dir: Path, experiments: list[str], overwrite: bool = False
            ) -> tuple[pd.DataFrame, bool]:
    """The paper's rows (one per run) and the sample / trajectory tables for Figs. 1 and 4; and
    whether ``runs.csv`` was written (False: the same rows as before). The rows of
    ``experiments`` come from ``work_dir``, those of the others stay as ``out_dir`` holds them
    (:func:`bench.studies.study.merge_into`: :class:`NotWritten` if rows would be lost)."""
    df = load(work_dir)
    df = merge_into(out_dir, df[df.experiment.isin(experiments)], experiments, overwrite)
    df = df.sort_values(["experiment", "method", "noise", "test_noise", "gamma", "seed"], kind="stable")
    out_dir.mkdir(parents=True, exist_ok=True)
    written = write_table(df, out_dir / "runs.csv")
    df = load(out_dir / "runs.csv")  # the table as shipped: the report and figures read only it
    fig1 = df[(df.experiment == "fig1") & (df.status == "ok")]
    if len(fig1) and (Path(fig1.run_dir.iloc[0]) / "sample.npz").is_file():
        s = np.load(Path(fig1.run_dir.iloc[0]) / "sample.npz", allow_pickle=False)
        cols = {f"x{i + 1}": s["x"][:, i] for i in range(s["x"].shape[1])}
        cols |= {f"z{i + 1}": s["z"][:, i] for i in range(s["z"].shape[1])}
        pd.DataFrame(cols).to_csv(out_dir / "sample.csv", index=False)
    frames = []
    for _, row in df[(df.experiment == "fig4") & (df.status == "ok")].iterrows():
        if not (Path(row.run_dir) / "estimates.npz").is_file():  # kept from the table: so is its csv
            frames = []
            break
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


def main(argv: list[str] | None = None) -> int:
    parser = command_parser("python -m bench.paper", "Reproduce the paper's case study from scratch: run the experiments' sweeps as one batched "
                    "sweep, then write the table, the figures and REPORT.md (every claim of the paper with the "
                    "number measured and a verdict) into --results-dir.", """examples:
  python -m bench.paper                          # the default run: results/paper/, work in outputs/paper/
  python -m bench.paper --only fig2_sgd1         # the batch-1 SGD run, added to the same table
  python -m bench.paper --results-dir /tmp/try --work-dir /tmp/try-work data.n_test=1 --only fig1

A partial run (--only a part, or extra overrides) writes into a folder holding a table only with
--overwrite. docs: docs/studies/paper.md""")
    parser.add_argument("--results-dir", default=str(Path("results") / "paper"),
                        help="where the tables, figures and REPORT.md go (default results/paper)")
    parser.add_argument("--work-dir", default=str(Path("outputs") / "paper"),
                        help="the sweeps' results_dir: run directories and caches (default outputs/paper)")
    parser.add_argument("--only", nargs="*", default=EXPERIMENTS, choices=ALL_EXPERIMENTS, metavar="EXPERIMENT",
                        help=f"experiments to run (default {', '.join(EXPERIMENTS)}; also "
                             f"{', '.join(EXTRA_EXPERIMENTS)})")
    parser.add_argument("--skip-runs", action="store_true", help="only collect, plot and report")
    parser.add_argument("--overwrite", action="store_true",
                        help="replace the table in --results-dir even by a partial run or one with fewer rows")
    parser.add_argument("overrides", nargs="*", help="extra Hydra overrides for every sweep")
    args = parser.parse_args(argv)
    overrides = []
    for o in args.overrides:  # results_dir=PATH (Hydra style) redirects the outputs, too
        if o.startswith("results_dir="):
            args.results_dir = o.split("=", 1)[1]
        else:
            overrides.append(o)
    out_dir, work_dir = Path(args.results_dir), Path(args.work_dir)
    partial = set(args.only) - set(EXTRA_EXPERIMENTS) not in (set(), set(EXPERIMENTS))
    try:  # --only fig2_sgd1 adds its rows to the table; a part of the default run does not
        check_partial(out_dir, "changed settings" if overrides else "--only" if partial else None, args.overwrite)
    except NotWritten as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    start = time.perf_counter()
    seconds, code = ({}, 0) if args.skip_runs else run_sweeps(work_dir, args.only, overrides)
    if code == 2:
        return 2  # a bad input: nothing ran, nothing to collect
    try:
        df, written = collect(work_dir, out_dir, args.only, args.overwrite)
    except COLLECT_ERRORS as exc:
        return collect_error(exc, work_dir)
    unchanged = not written  # every run was skipped (or repeated a cached failure)
    if not args.skip_runs and (written or not (out_dir / "divergence.csv").is_file()):
        from bench.studies.divergence import diagnose

        diagnose(out_dir, df)  # the failed fits' first steps, replayed (divergence.csv)
    from bench.studies.plot import figure_tasks
    from bench.studies.report import report_body, write_report
    from bench.studies.study import read_timings, write_timings
    from bench.sweep.pool import Workers

    with Workers(2, preload=FIGURE_PRELOAD) as workers:  # the figures in two processes, the report's claims meanwhile here
        drawn = [workers.submit(task[0], *task[1:]) for task in figure_tasks(out_dir)]
        body = report_body(out_dir, df)
        figures = [p for f in drawn for p in f.result()]
    wall = time.perf_counter() - start
    if args.skip_runs or (unchanged and read_timings(out_dir)):
        timings = read_timings(out_dir)  # the same table as before: its timings are the old ones
    elif set(args.only) != set(EXPERIMENTS):  # a part: its sweep's time joins the earlier ones
        seconds = {", ".join(args.only): seconds["sweep"]}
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
