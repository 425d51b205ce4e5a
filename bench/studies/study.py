"""What every study shares: its sweeps run as their command lines (:func:`run_sweeps`), its
table written only when it changed (:func:`write_table`), its timings, and the command line of
a study beside the paper's (:func:`run_study`)."""

from __future__ import annotations

import io
import sys
import time
from collections.abc import Callable
from pathlib import Path

import pandas as pd

from bench.help import command_parser
from bench.store.results import ResultsFormatError, header_for, load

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


def experiment_jobs(name: str, extra: list[str]) -> list[list[str]]:
    """The jobs of an experiment's sweep: ``+experiment=NAME`` with each combination of its file's
    ``hydra.sweeper.params`` (read by Hydra's compose API), as the sweeper makes them."""
    from hydra import compose, initialize_config_dir

    import bench.config  # noqa: F401 - registers the structured-config schema
    from bench.config.registry import CONF_DIR
    from bench.sweep.batched import expand

    overrides = [f"+experiment={name}", *(o for o in extra if o.startswith("hydra.searchpath"))]
    with initialize_config_dir(config_dir=str(CONF_DIR), version_base="1.3"):
        cfg = compose(config_name="config", overrides=overrides, return_hydra_config=True)
    params = cfg.hydra.sweeper.get("params") or {}
    return [[f"+experiment={name}", *job] for job in expand([f"{k}={v}" for k, v in params.items()])]


def run_sweeps(work_dir: Path, experiments: list[str], extra: list[str]) -> tuple[dict[str, float], int]:
    """Run the experiments' sweeps as one batched sweep, its command line
    ``python -m bench.run -m hydra/launcher=batched hydra.sweeper.jobs_file=JOBS results_dir=WORK_DIR
    ... EXTRA`` (a process of its own): the jobs of every experiment (:func:`experiment_jobs`) are
    composed and checked before any runs (a bad input anywhere: exit 2, no row), their networks
    trained together in stacks (Figs. 1 and 4 evaluate Fig. 3's networks: trained once), then all
    the jobs run. Each job's directory is ``WORK_DIR/multirun/EXPERIMENT/N``. The one-line summary
    of every run goes to ``work_dir/sweeps.log``; progress and errors to stderr. Returns the
    sweep's seconds and its exit code (1: some runs failed; their rows say why)."""
    import subprocess

    import yaml

    work_dir.mkdir(parents=True, exist_ok=True)
    jobs = [job for name in experiments for job in experiment_jobs(name, extra)]
    jobs_file = work_dir / "jobs.yaml"
    jobs_file.write_text(yaml.safe_dump(jobs, default_flow_style=None, width=200))
    argv = ["-m", "hydra/launcher=batched", f"hydra.sweeper.jobs_file={jobs_file}", f"results_dir={work_dir}",
            f"hydra.sweep.dir={work_dir}/multirun", "hydra.sweep.subdir=${experiment}/${hydra.job.num}", *extra]
    print(f"[sweep] {len(jobs)} jobs of {', '.join(experiments)}: python -m bench.run {' '.join(argv)}",
          file=sys.stderr, flush=True)
    start = time.perf_counter()
    with open(work_dir / "sweeps.log", "a") as log:
        code = subprocess.run([sys.executable, "-m", "bench.run", *argv], stdout=log).returncode
    seconds = {"sweep": time.perf_counter() - start}
    if code == 2:
        print("[sweep] stopped at a bad input (see the error above); nothing ran", file=sys.stderr)
    elif code != 0:
        print(f"[sweep] some runs failed (exit {code}); their rows say why", file=sys.stderr)
    print(f"[sweep] done after {seconds['sweep']:.1f} s", file=sys.stderr, flush=True)
    return seconds, code


# Columns that say when, by which commit and from which cache a row was written, not what it holds.
BOOKKEEPING_COLUMNS = ("created", "code_version", "fit_cached")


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


class NotWritten(Exception):
    """A study's table (and so its figures and report) left as they were: the one-line reason."""


COLLECT_ERRORS = (FileNotFoundError, ResultsFormatError, NotWritten)


def collect_error(exc: Exception, work_dir: Path) -> int:
    """One line for what stopped a study's collection (no table, one that does not parse, one
    that would lose rows); the exit code 2."""
    what = (f"{work_dir}: no results table to collect (run without --skip-runs)"
            if isinstance(exc, FileNotFoundError) else str(exc))
    print(f"error: {what}", file=sys.stderr)
    return 2


def check_partial(out_dir: Path, partial: str | None, overwrite: bool) -> None:
    """Before any work: a partial run (``partial`` says how: ``--only``, changed settings) writes
    into a folder that already holds a study's table only with ``--overwrite``."""
    if partial and not overwrite and (out_dir / "runs.csv").exists():
        raise NotWritten(f"{out_dir} holds a study's table and this is a partial run ({partial}): "
                         f"pass --results-dir DIR to write elsewhere, or --overwrite to replace it")


def merge_into(out_dir: Path, new: pd.DataFrame, experiments: list[str], overwrite: bool) -> pd.DataFrame:
    """The table to write: the rows of ``experiments`` from ``new`` with the rows of every other
    experiment kept from the table in ``out_dir``. Raises :class:`NotWritten` (unless
    ``overwrite``) if that would hold fewer rows of an experiment than the table there."""
    path = out_dir / "runs.csv"
    if not path.exists():
        return new
    try:
        old = load(path)
    except (OSError, ValueError) as e:  # a table we cannot read is not replaced unasked
        if overwrite:
            return new
        raise NotWritten(f"{path}: unreadable ({e}); pass --overwrite to replace it") from None
    new = new[new.experiment.isin(experiments)]
    merged = pd.concat([old[~old.experiment.isin(experiments)], new], ignore_index=True)
    before, after = old.experiment.value_counts(), merged.experiment.value_counts()
    fewer = [f"{e}: {before[e]} -> {after.get(e, 0)}" for e in before.index if after.get(e, 0) < before[e]]
    if fewer and not overwrite:
        raise NotWritten(f"{path} not written: it would lose rows ({', '.join(sorted(fewer))}); "
                         f"pass --overwrite to replace it")
    return merged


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
        df = load(work_dir)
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


