"""The command of :mod:`bench.studies.paper`."""

from __future__ import annotations

import sys
import time
from pathlib import Path

from bench.help import command_parser
from bench.studies.paper import ALL_EXPERIMENTS, EXPERIMENTS, EXTRA_EXPERIMENTS, FIGURE_PRELOAD, collect
from bench.studies.study import COLLECT_ERRORS, NotWritten, check_partial, collect_error, run_sweeps
from bench.sweep.pool import die_with_study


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
    die_with_study()  # started by bench.studies.all: end with it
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
        df, written = collect(work_dir, out_dir, args.only, args.overwrite, overrides)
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
