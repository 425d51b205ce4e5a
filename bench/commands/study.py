"""The command line of a study beside the paper's (``python -m bench.NAME``: qube, designs,
inputs, pendulum), over :mod:`bench.studies.study`."""

from __future__ import annotations

import sys
import time
from collections.abc import Callable
from pathlib import Path

import pandas as pd

from bench.help import command_parser
from bench.store.results import load
from bench.studies.study import (
    COLLECT_ERRORS,
    NotWritten,
    check_partial,
    collect_error,
    merge_into,
    read_timings,
    run_sweeps,
    swept_rows,
    write_table,
    write_timings,
)
from bench.sweep.pool import die_with_study


def run_study(name: str, description: str, experiments: list[str], tags: list[str], sort_by: list[str],
              draw: Callable[[pd.DataFrame, Path], object],
              report: Callable[[Path, pd.DataFrame, dict[str, float]], object],
              argv: list[str] | None = None, folder: str | None = None,
              apart: dict[str, tuple[list[str], list[str]]] | None = None) -> int:
    """The command line of a study beside the paper's (``python -m bench.NAME``, e.g. qube,
    designs): run ``experiments`` into ``outputs/FOLDER`` (``--work-dir``; FOLDER is NAME unless
    given), keep the rows tagged ``tags`` in ``results/FOLDER/runs.csv`` (``--results-dir``),
    ``draw(ok_rows, out_dir)`` the
    figures and ``report(out_dir, rows, timings)`` REPORT.md; a rerun that skips every run keeps
    the old timings. ``apart``: parts run only on request, ``--only PART`` (its experiments and
    tags), their rows added to the same table beside the others' and their time to the timings.
    Exit code 2 on a bad input, 1 if a row failed."""
    folder = folder or name
    die_with_study()  # started by bench.studies.all: end with it
    apart = apart or {}
    extra_examples = "".join(f"\n  python -m bench.{name} --only {part}     # run apart, its rows added to the table"
                             for part in apart)
    parser = command_parser(f"python -m bench.{name}", description, f"""examples:
  python -m bench.{name}                      # results/{folder}/, work in outputs/{folder}/
  python -m bench.{name} --skip-runs          # only collect, plot and report from outputs/{folder}/
  python -m bench.{name} --results-dir /tmp/{name} --work-dir /tmp/{name}-work train.epochs=10

Changed settings write into a folder holding a table only with --overwrite.{extra_examples}
docs: docs/studies/{name}.md""")
    parser.add_argument("--results-dir", default=str(Path("results") / folder))
    parser.add_argument("--work-dir", default=str(Path("outputs") / folder))
    parser.add_argument("--skip-runs", action="store_true", help="only collect, plot and report")
    parser.add_argument("--overwrite", action="store_true",
                        help="replace the table in --results-dir even by a partial run or one with fewer rows")
    if apart:
        parser.add_argument("--only", choices=sorted(apart), help="run only this part (run apart from the study)")
    parser.add_argument("overrides", nargs="*", help="extra Hydra overrides for every sweep")
    args = parser.parse_args(argv)
    only = getattr(args, "only", None)
    if only:
        experiments, tags = apart[only]
    out_dir, work_dir = Path(args.results_dir), Path(args.work_dir)
    try:
        check_partial(out_dir, "changed settings" if args.overrides else None, args.overwrite)
    except NotWritten as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    out_dir.mkdir(parents=True, exist_ok=True)
    start = time.perf_counter()
    seconds: dict[str, float] = {}
    if not args.skip_runs:
        seconds, code = run_sweeps(work_dir, experiments, args.overrides)
        if code == 2:
            return 2
    table = out_dir / "runs.csv"
    try:
        df = swept_rows(load(work_dir), work_dir, experiments, args.overrides)
        df = merge_into(out_dir, df[df.experiment.isin(tags)], tags, args.overwrite)
    except COLLECT_ERRORS as exc:
        return collect_error(exc, work_dir)
    unchanged = not write_table(df.sort_values(sort_by, kind="stable"), table)
    df = load(table)
    ok = df[df.status == "ok"]
    draw(ok, out_dir)
    if only and not args.skip_runs:  # a part run apart: its time beside the study's
        write_timings(out_dir, {**read_timings(out_dir), only: seconds.get("sweep", 0.0)})
    elif not (args.skip_runs or (unchanged and read_timings(out_dir))):
        write_timings(out_dir, {**seconds, "total": time.perf_counter() - start})
    report(out_dir, df, read_timings(out_dir))  # the same table as before: its old timings
    print(f"[{name}] {len(df)} rows ({len(ok)} ok), figures and REPORT.md in {out_dir} "
          f"({time.perf_counter() - start:.0f} s)")
    return 0 if len(ok) == len(df) else 1


