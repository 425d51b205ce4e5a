"""The command of :mod:`bench.studies.leaderboard`: every shipped design on every task."""

from __future__ import annotations

import sys
import time
from pathlib import Path

import pandas as pd

from bench.help import command_parser
from bench.records import ConfigError
from bench.store.results import load
from bench.studies.leaderboard import (
    SHIPPED,
    TABLE,
    GridError,
    aggregate,
    heatmap,
    leaderboard,
    plan,
    report_lines,
    run_jobs,
    scored_rows,
    seed_work_table,
)
from bench.studies.study import NotWritten, check_partial, read_run_ids, read_timings, write_timings
from bench.studies.tasks import select
from bench.sweep.pool import die_with_study


def write_outputs(out_dir: Path, rows: pd.DataFrame, board: pd.DataFrame, tasks: list, entries: list,
                  seconds: float | None) -> None:
    """``runs.csv`` (every scored run, its leaderboard columns first), ``leaderboard.csv``,
    ``REPORT.md`` and ``fig_leaderboard``."""
    from bench.store.results import header_for
    from bench.studies.leaderboard import RUN_COLUMNS

    out_dir.mkdir(parents=True, exist_ok=True)
    if len(rows):
        ratios = sorted(c for c in rows.columns if c.startswith("ratio_"))
        suite = header_for([c for c in rows.columns if c not in RUN_COLUMNS and c not in ratios])
        rows = rows.reindex(columns=[*suite, *RUN_COLUMNS, *ratios])
        rows.sort_values(["task", "entry", "setting", "seed"], kind="stable").to_csv(out_dir / "runs.csv", index=False)
    board.to_csv(out_dir / TABLE, index=False)
    (out_dir / "REPORT.md").write_text("\n".join(report_lines(board, tasks, entries, seconds)))
    heatmap(board, tasks, entries, out_dir)


def main(argv: list[str] | None = None) -> int:
    parser = command_parser("python -m bench.leaderboard", "Every shipped design on every task: one score "
                            "(test RMSE over the constant predictor's, on the states the observer must estimate), "
                            "settings picked by validation, ranked with paired tests.", """examples:
  python -m bench.leaderboard                         # results/leaderboard/, work in outputs/leaderboard/
  python -m bench.leaderboard --task lorenz --task qube --results-dir /tmp/lb   # two tasks
  python -m bench.leaderboard --skip-runs             # only collect, rank and report
  python -m bench.leaderboard --results-dir /tmp/lb --work-dir /tmp/lb-work train.epochs=5

Rows of the shipped studies (results/*/runs.csv) with the same run id are reused, not rerun.
docs: docs/leaderboard.md""")
    parser.add_argument("--results-dir", default=str(Path("results") / "leaderboard"))
    parser.add_argument("--work-dir", default=str(Path("outputs") / "leaderboard"))
    parser.add_argument("--studies", default="results", help="the studies' results folders to reuse rows from")
    parser.add_argument("--task", action="append", metavar="NAME", help="only this task (repeatable; default: every task)")
    parser.add_argument("--design", action="append", metavar="NAME", choices=[e.name for e in SHIPPED],
                        help="only this design (repeatable; default: every shipped design)")
    parser.add_argument("--skip-runs", action="store_true", help="only collect, rank and report")
    parser.add_argument("--overwrite", action="store_true", help="replace the table in --results-dir even by a "
                        "partial run (some tasks, changed settings)")
    parser.add_argument("overrides", nargs="*", help="extra Hydra overrides for every run")
    args = parser.parse_intermixed_args(argv)
    out_dir, work_dir = Path(args.results_dir), Path(args.work_dir)
    die_with_study()  # started by bench.studies.all: end with it
    start = time.perf_counter()
    try:
        partial = ("some tasks" if args.task else "some designs" if args.design
                   else "changed settings" if args.overrides else None)
        entries = [e for e in SHIPPED if not args.design or e.name in args.design]
        check_partial(out_dir, partial, args.overwrite)
        tasks = select(args.task)
        print(f"[leaderboard] {len(tasks)} tasks x {len(entries)} designs: composing and checking every job",
              file=sys.stderr, flush=True)
        todo = plan(tasks, entries, work_dir, extra=args.overrides)
    except (NotWritten, ConfigError, GridError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    seconds = None
    if not args.skip_runs:
        copied = seed_work_table(work_dir, Path(args.studies), tasks)
        print(f"[leaderboard] {copied} rows of the studies reused; {len(todo.jobs)} jobs, "
              f"{len(todo.not_applicable)} (task, design) pairs not applicable", file=sys.stderr, flush=True)
        seconds, code, ids = run_jobs(todo.jobs, work_dir, args.overrides)
        if code == 2:
            print("[leaderboard] stopped at a bad input (see the error above); nothing ran", file=sys.stderr)
            return 2
    else:
        known = read_run_ids(work_dir)
        if known is None:
            print(f"error: {work_dir}: no record of the leaderboard's runs; run without --skip-runs", file=sys.stderr)
            return 2
        ids = {i: rid for i, (_, rid) in known.items()}
    try:
        table = load(work_dir)
    except FileNotFoundError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    rows = scored_rows(todo.jobs, ids, table)
    board = leaderboard(rows, tasks, entries, todo.not_applicable)
    out_dir.mkdir(parents=True, exist_ok=True)
    if seconds is not None:
        write_timings(out_dir, {"sweep": seconds, "total": time.perf_counter() - start})
    total = read_timings(out_dir).get("total")
    write_outputs(out_dir, rows, board, tasks, entries, total)
    for line in aggregate(board).itertuples():
        print(f"[leaderboard] {line.entry}: mean rank {line.mean_rank:.2f} over {line.tasks} tasks, best or tied "
              f"on {int(line.best_or_tied)}")
    print(f"[leaderboard] {len(board)} (task, design) cells, {len(rows)} runs; leaderboard.csv, REPORT.md and "
          f"fig_leaderboard in {out_dir} ({time.perf_counter() - start:.0f} s)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
