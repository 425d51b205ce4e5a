"""What every study shares: its sweeps run as their command lines (:func:`run_sweeps`), its
table written only when it changed (:func:`write_table`), its timings, and the guards of a
partial run (its command line: :func:`bench.commands.study.run_study`)."""

from __future__ import annotations

import io
import sys
import time
from collections.abc import Sequence
from pathlib import Path

import pandas as pd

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
    jobs = [job for name in experiments for job in experiment_jobs(name, extra)]
    took, code = launch_batched(work_dir, jobs, extra, "${experiment}/${hydra.job.num}",
                                f"[sweep] {len(jobs)} jobs of {', '.join(experiments)}")
    seconds = {"sweep": took}
    if code != 2:
        record_sweeps(work_dir, experiments, extra)
    if code == 2:
        print("[sweep] stopped at a bad input (see the error above); nothing ran", file=sys.stderr)
    elif code != 0:
        print(f"[sweep] some runs failed (exit {code}); their rows say why", file=sys.stderr)
    print(f"[sweep] done after {seconds['sweep']:.1f} s", file=sys.stderr, flush=True)
    return seconds, code


RUN_IDS = ".run-ids.json"  # work_dir/.run-ids.json: the launcher's {job number: [overrides, run id]}


def launch_batched(work_dir: Path, jobs: list[list[str]], extra: Sequence[str], subdir: str, what: str
                   ) -> tuple[float, int]:
    """``jobs`` (override lists) as one batched sweep, ``python -m bench.run -m
    hydra/launcher=batched hydra.sweeper.jobs_file=JOBS results_dir=WORK_DIR ... EXTRA``, a process
    of its own that ends with this one; each job's directory ``WORK_DIR/multirun/SUBDIR``, the run
    ids in ``WORK_DIR/.run-ids.json``, the runs' summaries in ``sweeps.log``. ``what`` starts the
    line that says so. The seconds and the exit code."""
    import subprocess

    import yaml

    from bench.sweep.pool import study_env

    work_dir.mkdir(parents=True, exist_ok=True)
    jobs_file = work_dir / "jobs.yaml"
    jobs_file.write_text(yaml.safe_dump(jobs, default_flow_style=None, width=200))
    ids_file = work_dir / RUN_IDS
    ids_file.unlink(missing_ok=True)
    argv = ["-m", "hydra/launcher=batched", f"hydra.sweeper.jobs_file={jobs_file}", f"results_dir={work_dir}",
            f"hydra.sweep.dir={work_dir}/multirun", f"hydra.sweep.subdir={subdir}",
            f"hydra.launcher.run_ids_file={ids_file}", *extra]
    print(f"{what}: python -m bench.run {' '.join(argv)}", file=sys.stderr, flush=True)
    start = time.perf_counter()
    with open(work_dir / "sweeps.log", "a") as log:
        code = subprocess.run([sys.executable, "-m", "bench.run", *argv], stdout=log, env=study_env()).returncode
    return time.perf_counter() - start, code


def read_run_ids(work_dir: Path) -> dict[int, tuple[list[str], str]] | None:
    """The launcher's record of the last sweep in ``work_dir`` (job number -> its overrides and
    run id), or None where there is none (the launcher stopped before it checked the jobs)."""
    import json

    try:
        known = json.loads((work_dir / RUN_IDS).read_text())
        return {int(i): (list(o), str(rid)) for i, (o, rid) in known.items()}
    except (OSError, ValueError, TypeError, AttributeError):
        return None


SWEEPS = "sweeps"  # work_dir/sweeps/EXPERIMENT.json: the runs the last sweep of each experiment made


def record_sweeps(work_dir: Path, experiments: list[str], extra: list[str]) -> None:
    """Per experiment, the settings (``extra``: the command line's overrides) and the run ids of
    the sweep just run (:func:`read_run_ids`): what :func:`swept_rows` collects."""
    import json

    known = read_run_ids(work_dir)
    if known is None:
        return  # (the launcher stopped before it checked the jobs: nothing ran)
    jobs = known.values()
    folder = work_dir / SWEEPS
    folder.mkdir(exist_ok=True)
    for name in experiments:
        ids = [rid for overrides, rid in jobs if overrides and overrides[0] == f"+experiment={name}"]
        (folder / f"{name}.json").write_text(json.dumps({"overrides": list(extra), "run_ids": ids}))


def swept_rows(df: pd.DataFrame, work_dir: Path, experiments: list[str], overrides: list[str]) -> pd.DataFrame:
    """The rows of ``df`` (the work directory's table) that the last sweep of each experiment
    made, as :func:`record_sweeps` recorded them; :class:`NotWritten` where that sweep ran with
    other settings than ``overrides`` (the work directory holds another protocol's runs), or was
    never recorded."""
    import json

    ids: set[str] = set()
    for name in experiments:
        path = work_dir / SWEEPS / f"{name}.json"
        try:
            record = json.loads(path.read_text())
            ran, run_ids = list(record["overrides"]), set(record["run_ids"])
        except (OSError, ValueError, KeyError, TypeError):
            raise NotWritten(f"{work_dir}: no record of the runs of {name}'s sweep; run without --skip-runs") from None
        if ran != list(overrides):
            raise NotWritten(f"{work_dir}: {name}'s last sweep ran with {' '.join(ran) or 'the study settings'}, "
                             f"not {' '.join(overrides) or 'the study settings'}; run again, or collect with "
                             "the same overrides")
        ids |= run_ids
    return df[df.run_id.isin(ids)]


# Columns that say when, by which commit and from which cache a row was written, not what it holds.
BOOKKEEPING_COLUMNS = ("created", "code_version", "fit_cached")


def write_table(df: pd.DataFrame, path: Path) -> bool:
    """Write a study's table (every setting too), unless the file there holds the same rows but
    for :data:`BOOKKEEPING_COLUMNS`: a rerun that only re-executed runs whose failure is cached
    (they fail again, the same way) leaves the shipped table, and so its timings, as they were.
    Returns whether it wrote."""
    df = df.reset_index(drop=True)
    df = df.reindex(columns=header_for(list(df.columns)))  # a table of an older suite lacks the newer columns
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
