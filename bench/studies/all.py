"""``python -m bench.studies.all`` (``kkl-bench regenerate``): every shipped study run from empty
work directories into a scratch folder, and what changed against the shipped tables.

Each study (:func:`bench.studies.registry.studies`) runs by its own command, its default run and
then each part run apart (``--only PART``: the paper's batch-1 SGD run, HyperKKL's benchmark),
with ``--results-dir SCRATCH/results/FOLDER --work-dir SCRATCH/work/FOLDER``. Per study it
prints the rows, the wall time and, per metric, the largest relative difference against
``results/FOLDER/runs.csv``, rows matched by their settings (every setting column, not the run
id, which follows the code). ``--check`` exits 1 if a metric differs beyond ``--rtol``, a status
changed, or a row is missing or new; ``--write`` replaces ``results/FOLDER`` by the scratch's
folder of each study whose run completed (exit code 0, or 1: some rows failed, as their rows
say).
"""

from __future__ import annotations

import shutil
import subprocess
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd

from bench.help import command_parser
from bench.studies.registry import Study, studies

# Columns that say where, when and by what a row was written, or how long it took: compared by nobody.
BOOKKEEPING = ("run_id", "run_dir", "created", "code_version", "source_hash", "torch_version", "fit_cached",
               "threads", "cache", "force", "save_estimates", "save_sample")
# The settings that tell rows apart beside every dotted ``group.key`` column.
SETTINGS = ("experiment", "system", "method", "gamma", "weight", "noise", "test_noise", "seed", "hidden",
            "optimizer", "epochs", "n_z", "alpha", "input", "test_input")


def is_timing(column: str) -> bool:
    return "seconds" in column


def setting_columns(df: pd.DataFrame) -> list[str]:
    return [c for c in df.columns if (c in SETTINGS or "." in c) and not is_timing(c)]


def metric_columns(df: pd.DataFrame) -> list[str]:
    keys = set(setting_columns(df))
    return [c for c in df.columns if c not in keys and c not in BOOKKEEPING and not is_timing(c)]


@dataclass
class Comparison:
    rows: int
    missing: int  # rows of the shipped table without a new row of the same settings
    new: int  # and the other way round
    changed: dict[str, float]  # metric -> largest relative difference (inf: a value appeared or vanished)
    text_changed: dict[str, int]  # a non-numeric metric (status, ...) -> rows that differ

    def worst(self) -> float:
        return max(self.changed.values(), default=0.0)


def _text(v: object) -> str:
    """A setting's value as text, numbers alike whether a table read them as ints or floats."""
    if v is None or (isinstance(v, float) and np.isnan(v)):
        return ""
    if isinstance(v, (int, float, np.integer, np.floating)) and not isinstance(v, bool):
        return repr(float(v))
    return str(v)


def _key(df: pd.DataFrame, keys: list[str]) -> list[str]:
    return ["|".join(_text(v) for v in row) for row in df[keys].itertuples(index=False)] if keys else [""] * len(df)


def compare(shipped: pd.DataFrame, new: pd.DataFrame) -> Comparison:
    """The new table against the shipped one, rows matched by their settings (in order within
    rows of equal settings)."""
    keys = [c for c in setting_columns(shipped) if c in new.columns]
    a, b = shipped.copy(), new.copy()
    a["_key"], b["_key"] = _key(a, keys), _key(b, keys)
    a["_n"], b["_n"] = a.groupby("_key").cumcount(), b.groupby("_key").cumcount()
    merged = a.merge(b, on=["_key", "_n"], how="outer", suffixes=("", "__new"), indicator=True)
    both = merged[merged["_merge"] == "both"]
    changed: dict[str, float] = {}
    text: dict[str, int] = {}
    for col in metric_columns(shipped):
        if col + "__new" not in both.columns:
            continue
        old, fresh = both[col], both[col + "__new"]
        x, y = pd.to_numeric(old, errors="coerce"), pd.to_numeric(fresh, errors="coerce")
        numeric = x.notna() | y.notna()
        if (old.notna() & x.isna()).any() or (fresh.notna() & y.isna()).any():
            differs = (old.astype(str) != fresh.astype(str)) & (old.notna() | fresh.notna())
            if differs.any():
                text[col] = int(differs.sum())
            continue
        if not numeric.any():
            continue
        xv, yv = x.to_numpy(float), y.to_numpy(float)
        one_missing = np.isnan(xv) != np.isnan(yv)
        with np.errstate(invalid="ignore", divide="ignore"):
            rel = np.abs(xv - yv) / np.maximum(np.maximum(np.abs(xv), np.abs(yv)), 1e-300)
        rel = np.where(np.isnan(xv) & np.isnan(yv), 0.0, rel)
        rel = np.where(xv == yv, 0.0, rel)
        worst = float(np.inf) if one_missing.any() else float(np.nanmax(rel)) if len(rel) else 0.0
        if worst > 0:
            changed[col] = worst
    return Comparison(len(new), int((merged["_merge"] == "left_only").sum()),
                      int((merged["_merge"] == "right_only").sum()), changed, text)


def run_study(study: Study, scratch: Path) -> tuple[int, float]:
    """The study's default run and its parts, from empty work directories; the worst exit code
    and the wall seconds."""
    from bench.sweep.pool import study_env

    results, work = scratch / "results" / study.folder, scratch / "work" / study.folder
    for folder in (results, work):
        if folder.exists():
            shutil.rmtree(folder)
    base = [sys.executable, "-m", f"bench.{study.name}", "--results-dir", str(results),
            "--work-dir", str(work), *(["--studies", str(scratch / "results")] if study.reuses_studies else [])]
    start = time.perf_counter()
    codes = [subprocess.run(base, env=study_env()).returncode]
    for part in study.parts:
        codes.append(subprocess.run([*base, "--only", part], env=study_env()).returncode)
    return max(codes), time.perf_counter() - start


def summary_line(study: Study, code: int, seconds: float, cmp: Comparison | None) -> str:
    head = f"[{study.name}] exit {code}, {seconds:.0f} s"
    if cmp is None:
        return f"{head}: no shipped table to compare with"
    worst = ", ".join(f"{k} {v:.2g}" for k, v in sorted(cmp.changed.items(), key=lambda kv: -kv[1])[:6])
    text = ", ".join(f"{k} in {n} rows" for k, n in cmp.text_changed.items())
    return (f"{head}: {cmp.rows} rows ({cmp.missing} shipped rows missing, {cmp.new} new); largest relative "
            f"change {cmp.worst():.2g}" + (f" ({worst})" if worst else "") + (f"; changed: {text}" if text else ""))


def main(argv: list[str] | None = None) -> int:
    names = [s.name for s in studies()]
    parser = command_parser(
        "python -m bench.studies.all",
        "Regenerate every shipped result: each study (and its parts run apart) from empty work "
        "directories into a scratch folder; per study the rows, the wall time and the largest relative "
        "change of every metric against the shipped table.", """examples:
  python -m bench.studies.all                       # everything into outputs/regenerate/, compared with results/
  python -m bench.studies.all --only paper qube     # some studies
  python -m bench.studies.all --check               # exit 1 if a number changed beyond --rtol
  python -m bench.studies.all --write               # and replace results/ by what was regenerated

docs: docs/performance.md""")
    parser.add_argument("--only", nargs="*", default=names, choices=names, metavar="STUDY",
                        help=f"the studies to run (default all: {', '.join(names)})")
    parser.add_argument("--scratch", default=str(Path("outputs") / "regenerate"),
                        help="the scratch folder (default outputs/regenerate)")
    parser.add_argument("--results", default="results", help="the shipped results (default results)")
    parser.add_argument("--rtol", type=float, default=1e-9, help="round-off: the largest relative change "
                        "--check accepts (default 1e-9)")
    parser.add_argument("--check", action="store_true", help="exit 1 on a change beyond --rtol, a status "
                        "changed, or a row missing or new")
    parser.add_argument("--write", action="store_true", help="replace each regenerated study's folder of "
                        "--results by the scratch's")
    args = parser.parse_args(argv)
    if not (args.rtol >= 0):
        print(f"error: --rtol: must be a number >= 0, got {args.rtol}", file=sys.stderr)
        return 2
    scratch, shipped = Path(args.scratch), Path(args.results)
    failed = False
    lines = []
    for study in (s for s in studies() if s.name in args.only):
        code, seconds = run_study(study, scratch)
        new_dir = scratch / "results" / study.folder
        old_table = shipped / study.folder / "runs.csv"
        cmp = None
        if old_table.is_file() and (new_dir / "runs.csv").is_file():
            cmp = compare(pd.read_csv(old_table, low_memory=False), pd.read_csv(new_dir / "runs.csv", low_memory=False))
        line = summary_line(study, code, seconds, cmp)
        lines.append(line)
        print(line, flush=True)
        bad = code not in (0, 1) or not (new_dir / "runs.csv").is_file()
        if args.check and (bad or cmp is None or cmp.worst() > args.rtol or cmp.text_changed or cmp.missing or cmp.new):
            failed = True
        if args.write and not bad:
            target = shipped / study.folder
            if target.exists():
                shutil.rmtree(target)
            shutil.copytree(new_dir, target)
            print(f"[{study.name}] wrote {target}", flush=True)
        elif args.write:
            print(f"[{study.name}] not written: the study did not complete (exit {code})", file=sys.stderr)
            failed = True
    print("\n".join(["", "summary:", *lines]))
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
