"""``python -m bench.leaderboard``: every shipped design on every task (:mod:`bench.studies.tasks`),
scored on one yardstick and ranked; ``python -m bench.score`` puts a user's observer among them.

The protocol, the same for every design:

- **Runs.** A design (:class:`Entry`: a method and its overrides, e.g. ``mlp`` under
  ``kkl.input_mode=affine``) runs on a task's protocol at every setting of its method's search
  grid (``conf/search/METHOD.yaml`` beside the method's ``conf/method/METHOD.yaml``, or the same
  in a user's folder: wm's gamma, pon's weight, the Kalman filters' q; none for a method without
  one) and every seed of the task. The grid is the leaderboard's protocol, not a run setting: it
  moves no run id.
- **Selection by validation only.** Per task and design, the setting of least mean validation
  loss (``val_mse``) over the seeds, among the settings every seed of which ran; test numbers
  never enter a choice. The scored rows say which setting was picked (``setting``).
- **The score** of a run: per state of the task's ``score_states`` (the unmeasured ones), the test
  RMSE over the constant predictor's (the training data's mean; ``rmse_NAME / trivial_rmse_NAME``),
  averaged over those states. Lower is better; 1 is the constant predictor. A run flagged
  diverged is scored as it is (it is what the observer does) and counted.
- **Ranking.** Per task, designs by their mean score over the seeds; each is tested against the
  best by a paired t-test over the seeds (the seeds share their data), Holm-corrected over the
  task's designs: ``tied`` with the best where the test cannot tell them apart. The aggregate:
  the mean rank over the tasks a design ran, and the tasks where it is best or tied.
- **Not applicable** is a result with its reason, not an error: a design whose config the task's
  protocol refuses (one line), an observer that takes no input on a task with one, a model-based
  filter on a task whose system has no model.

Runs that already exist with the same run id (a study's shipped rows, the same protocol) are
reused, not retrained: the work table is seeded with them and the sweep skips them.
"""

from __future__ import annotations

import inspect
import itertools
import math
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pandas as pd

from bench.store.results import SCORE_COLUMNS as RUN_COLUMNS  # the scored rows' own columns
from bench.studies.stats import family_verdicts, paired_test
from bench.studies.tasks import Task

__all__ = ["RUN_COLUMNS", "SHIPPED", "Entry", "Task", "leaderboard", "plan"]

TABLE = "leaderboard.csv"
STUDY_TABLES = ("paper", "designs", "inputs", "qube", "double_pendulum")  # results/NAME/runs.csv, reused


@dataclass(frozen=True)
class Entry:
    """A design on the leaderboard: its name and the overrides that make it."""

    name: str
    overrides: tuple[str, ...]
    inputs_only: bool = False  # an input-aware mode: only on tasks with an input
    needs_model: bool = False  # a model-based filter: only on tasks whose system has a model
    reference: bool = False  # told the system's equations: a reference, not an entry that learns

    @property
    def method(self) -> str:
        return next(o.split("=", 1)[1] for o in self.overrides if o.startswith("method="))


SHIPPED = [
    Entry("mlp", ("method=mlp",)),
    Entry("pon", ("method=pon",)),
    Entry("wm", ("method=wm",)),
    Entry("sn", ("method=sn",)),
    Entry("orth", ("method=orth",)),
    Entry("aol", ("method=aol",)),
    Entry("mlp-filter", ("method=mlp", "kkl.input_mode=filter"), inputs_only=True),
    Entry("mlp-affine", ("method=mlp", "kkl.input_mode=affine"), inputs_only=True),
    Entry("mlp-hyper", ("method=mlp", "kkl.input_mode=hyper"), inputs_only=True),
    Entry("kernel", ("method=kernel",)),
    Entry("sindy_ekf", ("method=sindy_ekf",)),
    Entry("sindy_ukf", ("method=sindy_ukf",)),
    Entry("ekf", ("method=ekf",), needs_model=True, reference=True),
    Entry("ukf", ("method=ukf",), needs_model=True, reference=True),
]


@dataclass(frozen=True)
class Job:
    task: Task
    entry: Entry
    setting: str  # the search grid's point, "k=v k=v" ("" for none)
    seed: int

    def overrides(self) -> list[str]:
        return [*self.task.protocol, *self.entry.overrides, *self.setting.split(), f"seed={self.seed}"]


@dataclass
class Plan:
    """What the leaderboard runs: the jobs, and the (task, entry) pairs that are not applicable."""

    jobs: list[Job] = field(default_factory=list)
    not_applicable: dict[tuple[str, str], str] = field(default_factory=dict)
    first_ids: dict[tuple[str, str], tuple[str, int, str]] = field(default_factory=dict)  # setting, seed, run id


class GridError(ValueError):
    """A search grid file that is not a mapping of keys to non-empty lists of values (one line)."""


def search_grid(method: str, searchpath: Sequence[str] = ()) -> list[str]:
    """The settings of ``search/METHOD.yaml`` (``{key: [values]}``, read as plain YAML), each as
    ``"k=v ..."``; ``[""]`` for a method without one."""
    import yaml

    from bench.config.registry import options

    path = options("search", searchpath).get(method)
    if path is None:
        return [""]
    try:
        grid = yaml.safe_load(path.read_text(encoding="utf-8")) or {}
    except (OSError, UnicodeDecodeError, yaml.YAMLError) as exc:
        raise GridError(f"{path}: not readable YAML ({type(exc).__name__})") from None
    if not isinstance(grid, dict) or not all(isinstance(v, list) and v for v in grid.values()):
        raise GridError(f"{path}: must map each key to a non-empty list of values, e.g. gamma: [1, 10, 100]")
    keys = sorted(grid)
    return [" ".join(f"{k}={v:g}" if isinstance(v, float) else f"{k}={v}" for k, v in zip(keys, values))
            for values in itertools.product(*(grid[k] for k in keys))] or [""]


def _composer(searchpath: Sequence[str], work_dir: Path):  # noqa: ANN202 - a Hydra context and its composer
    from hydra import initialize_config_dir
    from hydra.core.global_hydra import GlobalHydra
    from hydra.types import RunMode

    import bench.config.schema  # noqa: F401 - the structured-config schema
    from bench.config.registry import CONF_DIR
    from bench.sweep.compose import Composer

    context = initialize_config_dir(config_dir=str(CONF_DIR), version_base="1.3", job_name="run")
    context.__enter__()
    loader = GlobalHydra.instance().config_loader()
    args = [f"results_dir={work_dir}", *(f"hydra.searchpath=[{','.join(searchpath)}]" for _ in [0] if searchpath)]
    master = loader.load_configuration("config", args, run_mode=RunMode.MULTIRUN)
    return context, Composer(loader, master)


def applicability(spec, entry: Entry, task: Task, has_input: bool) -> str:  # noqa: ANN001 - a RunSpec
    """"" where the design can take the task, else why not (one line)."""
    if entry.needs_model and not task.model:
        return "a model-based filter, and this task's system has no model"
    if has_input:
        observer = spec.build_observer()
        if len(inspect.signature(observer.estimate).parameters) < 3:
            return "its estimate takes no input u, and this task has one"
    return ""


def plan(tasks: Iterable[Task], entries: Iterable[Entry], work_dir: Path, extra: Sequence[str] = (),
         with_ids: bool = False) -> Plan:
    """Every job of every (task, entry), and the pairs that are not applicable with why; ``extra``:
    the command line's overrides, which every job gets (``hydra.searchpath`` among them); with
    ``with_ids`` the run id of each pair's first job as well."""
    from bench.config.identity import run_id
    from bench.config.registry import searchpath_from_argv
    from bench.config.spec import ConfigError, resolve

    out = Plan()
    searchpath = searchpath_from_argv(extra)
    extra = [o for o in extra if not o.startswith("hydra.")]
    context, composer = _composer(searchpath, work_dir)
    entries = list(entries)
    try:
        for task in tasks:
            try:
                first = resolve(composer.compose([*task.protocol, *extra, f"seed={task.seeds[0]}"]))
            except Exception as exc:  # noqa: BLE001 - Hydra's or the suite's: the task's protocol is wrong
                raise ConfigError(f"task {task.name}: its protocol {' '.join(task.protocol)} does not compose: "
                                  f"{' '.join(str(exc).split())}") from None
            has_input = first.input.name != "zero"
            for entry in entries:
                if entry.inputs_only and not has_input:
                    continue
                try:
                    spec = resolve(composer.compose([*task.protocol, *entry.overrides, *extra, f"seed={task.seeds[0]}"]))
                    why = applicability(spec, entry, task, has_input)
                except Exception as exc:  # noqa: BLE001 - any refusal is the reason, in one line
                    why = " ".join(str(exc).split()) or type(exc).__name__
                if why:
                    out.not_applicable[(task.name, entry.name)] = why
                    continue
                grid = search_grid(entry.method, searchpath)
                for setting in grid:
                    out.jobs += [Job(task, entry, setting, s) for s in task.seeds]
                if with_ids:  # the first job's run id: whether rows made elsewhere are this code's
                    first = Job(task, entry, grid[0], task.seeds[0])
                    out.first_ids[(task.name, entry.name)] = (grid[0] or "-", first.seed, run_id(
                        resolve(composer.compose([*first.overrides(), *extra]))))
    finally:
        context.__exit__(None, None, None)
    return out


def seed_work_table(work_dir: Path, results: Path, tasks: Iterable[Task]) -> int:
    """Copy into the work table the ok rows of the shipped studies' tables whose experiment a
    task's protocol names (``+experiment=NAME``), so that the sweep skips the runs whose run id
    they have (the same protocol, the same code); the rows copied."""
    import csv

    from bench.store.results import TABLE_NAME, append_row, ok_run_ids

    wanted = {o.split("=", 1)[1] for t in tasks for o in t.protocol if o.startswith("+experiment=")}
    table = work_dir / TABLE_NAME
    have = set(ok_run_ids(table)) if table.exists() else set()
    copied = 0
    for name in STUDY_TABLES:
        path = results / name / TABLE_NAME
        if not path.is_file():
            continue
        with open(path, newline="", encoding="utf-8") as fh:
            for row in csv.DictReader(fh):
                if row.get("status") == "ok" and row.get("experiment") in wanted and row["run_id"] not in have:
                    append_row(table, {k: v for k, v in row.items() if v != ""})
                    have.add(row["run_id"])
                    copied += 1
    return copied


def run_jobs(jobs: list[Job], work_dir: Path, extra: Sequence[str] = ()) -> tuple[float, int, dict[int, str]]:
    """The jobs as one batched sweep (:func:`bench.studies.study.launch_batched`); its seconds,
    exit code and each job's run id."""
    from bench.studies.study import launch_batched, read_run_ids

    seconds, code = launch_batched(work_dir, [j.overrides() for j in jobs], extra, "${hydra.job.num}",
                                   f"[leaderboard] {len(jobs)} jobs")
    return seconds, code, {i: rid for i, (_, rid) in (read_run_ids(work_dir) or {}).items()}


def ratios(row: pd.Series | dict, states: Sequence[str]) -> dict[str, float]:
    """Per state of ``states``, a run's test RMSE over the constant predictor's (NaN where a state
    has no number)."""
    return {s: float(row.get(f"rmse_{s}", math.nan)) / float(row.get(f"trivial_rmse_{s}", math.nan)) for s in states}


def score(row: pd.Series | dict, states: Sequence[str]) -> float:
    """The task's score of one run: the mean over ``states`` of its test RMSE over the constant
    predictor's (NaN where a state has no number)."""
    values = list(ratios(row, states).values())
    return float(np.mean(values)) if values else math.nan


def scored_rows(jobs: list[Job], ids: dict[int, str], table: pd.DataFrame) -> pd.DataFrame:
    """The run's row of every job (its last row in the work table), with the leaderboard's
    columns (:data:`RUN_COLUMNS`) and the per-state ratios ``ratio_NAME``."""
    by_id = table.drop_duplicates("run_id", keep="last").set_index("run_id")
    rows = []
    for i, job in enumerate(jobs):
        rid = ids.get(i)
        if rid is None or rid not in by_id.index:
            continue
        row = by_id.loc[rid].to_dict()
        row["run_id"] = rid
        per_state = ratios(row, job.task.score_states)
        row.update(task=job.task.name, task_version=job.task.version, task_digest=job.task.digest(),
                   entry=job.entry.name, setting=job.setting or "-", score=float(np.mean(list(per_state.values()))),
                   **{f"ratio_{s}": v for s, v in per_state.items()})
        rows.append(row)
    return pd.DataFrame(rows)


def pick(rows: pd.DataFrame, seeds: Sequence[int]) -> tuple[str | None, pd.DataFrame, str]:
    """One design's rows on one task: the setting of least mean validation loss among those
    whose every seed ran ok with a validation loss, its rows, and "" or why none could be picked."""
    full = rows[(rows.status == "ok")].groupby("setting").filter(
        lambda g: set(g.seed) >= set(seeds) and g.val_mse.notna().all() and np.isfinite(g.score).all())
    if full.empty:
        failed = rows[rows.status != "ok"].status.value_counts()
        why = ", ".join(f"{k} ({v})" for k, v in failed.items()) or "no setting ran on every seed"
        return None, rows.iloc[:0], f"failed: {why}"
    best = full.groupby("setting").val_mse.mean().idxmin()
    return str(best), full[full.setting == best], ""


def t_interval(values: np.ndarray) -> tuple[float, float]:
    """The 95 % t-interval of the mean over seeds (NaN under two values)."""
    from scipy import stats

    v = np.asarray(values, float)
    if len(v) < 2:
        return math.nan, math.nan
    half = float(stats.t.ppf(0.975, len(v) - 1) * v.std(ddof=1) / math.sqrt(len(v)))
    return float(v.mean() - half), float(v.mean() + half)


def leaderboard(rows: pd.DataFrame, tasks: Sequence[Task], entries: Sequence[Entry],
                not_applicable: dict[tuple[str, str], str]) -> pd.DataFrame:
    """Task x design: the picked setting, the score's mean and 95 % interval over seeds, the
    per-state ratios, the rank, whether tied with the best (paired tests against the best,
    Holm-corrected over the task's designs), the runs flagged diverged, or n/a / failed with why."""
    out = []
    for task in tasks:
        picked: dict[str, pd.DataFrame] = {}
        lines: dict[str, dict] = {}
        for entry in entries:
            key = (task.name, entry.name)
            base = {"task": task.name, "task_version": task.version, "task_digest": task.digest(), "entry": entry.name}
            if key in not_applicable:
                lines[entry.name] = {**base, "status": "n/a", "reason": not_applicable[key]}
                continue
            mine = rows[(rows.task == task.name) & (rows.entry == entry.name)] if len(rows) else rows
            if mine.empty:
                continue
            setting, chosen, why = pick(mine, task.seeds)
            if setting is None:
                lines[entry.name] = {**base, "status": "failed", "reason": why}
                continue
            picked[entry.name] = chosen.set_index("seed").score
            lo, hi = t_interval(chosen.score.to_numpy())
            line = {**base, "status": "ok", "reason": "", "setting": setting, "seeds": len(chosen),
                    "score": float(chosen.score.mean()), "score_low": lo, "score_high": hi,
                    "diverged": int(chosen.get("diverged", pd.Series(False)).fillna(False).astype(bool).sum())}
            line.update({f"ratio_{s}": float(chosen[f"ratio_{s}"].mean()) for s in task.score_states})
            lines[entry.name] = line
        if picked:
            order = sorted(picked, key=lambda e: lines[e]["score"])
            best = order[0]
            others = order[1:]
            verdicts = family_verdicts([paired_test(picked[e], picked[best]) for e in others])[0] if others else []
            for rank, e in enumerate(order, 1):
                lines[e]["rank"] = rank
            lines[best]["tied"] = True
            for e, v in zip(others, verdicts):
                lines[e]["tied"] = v == "no difference"
        out += list(lines.values())
    return pd.DataFrame(out)


def aggregate(board: pd.DataFrame) -> pd.DataFrame:
    """Per design: the tasks it ran, its mean rank over them, and the tasks where it is best or tied."""
    ok = board[board.status == "ok"]
    if ok.empty:
        return pd.DataFrame(columns=["entry", "tasks", "mean_rank", "best_or_tied"])
    g = ok.groupby("entry", sort=False)
    out = pd.DataFrame({"tasks": g.size(), "mean_rank": g["rank"].mean(), "best_or_tied": g["tied"].sum()})
    return out.sort_values(["mean_rank", "best_or_tied"], ascending=[True, False]).reset_index()


def _cell(line: pd.Series) -> str:
    if line.status != "ok":
        return line.status
    mark = " **=**" if line.tied and line["rank"] > 1 else (" **best**" if line["rank"] == 1 else "")
    return f"{line.score:.3g}{mark}"


def report_lines(board: pd.DataFrame, tasks: Sequence[Task], entries: Sequence[Entry], seconds: float | None) -> list[str]:
    """The REPORT's lines: the table, each task's ranking, the aggregate, what the filters are told."""
    names = [e.name for e in entries if e.name in set(board.entry)]
    lines = ["# Leaderboard", "",
             "Written by `python -m bench.leaderboard` from `runs.csv`. The score of a design on a task: per "
             "state the observer must estimate (the task's `score_states`), the test RMSE over the constant "
             "predictor's (the training data's mean), averaged over those states and then over the task's seeds "
             "(lower is better; 1 is the constant predictor). Each design's setting (its method's search grid) is "
             "picked by the least mean validation loss; tests never enter a choice. **best**: the lowest mean; "
             "**=**: tied with it (paired t-test over the seeds against the best, Holm-corrected over the task's "
             "designs, 5 %). n/a: the design cannot take the task (the reason is in `leaderboard.csv`).", ""]
    if seconds is not None:
        lines += [f"The leaderboard took {seconds:.0f} s from its work directory (studies' rows reused where their "
                  "run ids match).", ""]
    shown = {e.name: f"{e.name} (reference)" if e.reference else e.name for e in entries}
    lines += ["| task | " + " | ".join(shown[n] for n in names) + " |", "|---|" + "---|" * len(names)]
    for task in tasks:
        t = board[board.task == task.name].set_index("entry")
        if t.empty:
            continue
        lines.append(f"| {task.label} | " + " | ".join(_cell(t.loc[n]) if n in t.index else "" for n in names) + " |")
    agg = aggregate(board)
    if len(agg):
        lines += ["", "## Over all tasks", "", "| design | tasks | mean rank | best or tied |", "|---|---|---|---|"]
        lines += [f"| {shown.get(r.entry, r.entry)} | {r.tasks} | {r.mean_rank:.2f} | {int(r.best_or_tied)} |"
                  for r in agg.itertuples()]
    lines += ["", "## Per task", "", "Each task's designs by mean score (≈: tied with the best; the picked setting "
              "beside each).", ""]
    for task in tasks:
        t = board[(board.task == task.name) & (board.status == "ok")].sort_values("rank")
        if t.empty:
            continue
        order = "".join(("" if r.rank == 1 else " ≈ " if r.tied else " < ") + f"{r.entry} ({r.score:.3g}; {r.setting})"
                        for r in t.itertuples())
        lines += [f"- **{task.label}** ({', '.join(task.score_states)}): {order}"]
        na = board[(board.task == task.name) & (board.status != "ok")]
        lines += [f"  - {r.entry}: {r.status}, {r.reason}" for r in na.itertuples()]
    lines += ["", "The references (ekf, ukf) are told the system's equations (the recorded systems: the Qube's "
              "published parameters, the double pendulum's identified on its training pieces) and the test noise "
              "level (R = σ²); their q is picked by validation like every other design's setting. sindy_ekf and "
              "sindy_ukf are the same filters on a model identified from the task's training data by SINDy, told "
              "the training noise only; the learned observers know neither the model nor the test noise. Ranks "
              "and ties count every design, the references included.", ""]
    return lines


def heatmap(board: pd.DataFrame, tasks: Sequence[Task], entries: Sequence[Entry], out_dir: Path) -> Path | None:
    """``fig_leaderboard``: the scores, task x design, the best and the tied marked."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from bench.studies.plot import save_figure

    names = [e.name for e in entries if e.name in set(board.entry)]
    labels = [t.label for t in tasks if t.name in set(board.task)]
    if not names or not labels:
        return None
    grid = np.full((len(labels), len(names)), np.nan)
    marks = [["" for _ in names] for _ in labels]
    for i, task in enumerate(t for t in tasks if t.name in set(board.task)):
        for j, name in enumerate(names):
            line = board[(board.task == task.name) & (board.entry == name)]
            if len(line) and line.status.iloc[0] == "ok":
                grid[i, j] = line.score.iloc[0]
                marks[i][j] = f"{line.score.iloc[0]:.2g}" + ("*" if line.tied.iloc[0] else "")
            elif len(line):
                marks[i][j] = line.status.iloc[0]
    fig, ax = plt.subplots(figsize=(1.0 + 0.8 * len(names), 1.0 + 0.45 * len(labels)))
    image = ax.imshow(np.log10(grid), cmap="viridis_r", aspect="auto")
    for i in range(len(labels)):
        for j in range(len(names)):
            ax.text(j, i, marks[i][j], ha="center", va="center", fontsize=7, color="white" if np.isfinite(grid[i, j]) else "black")
    ax.set_xticks(range(len(names)), names, rotation=45, ha="right")
    ax.set_yticks(range(len(labels)), labels)
    fig.colorbar(image, ax=ax, label="log10 score (test RMSE / constant predictor's)")
    ax.set_title("Leaderboard (* best or tied with it)")
    fig.tight_layout()
    return save_figure(fig, out_dir, "fig_leaderboard")
