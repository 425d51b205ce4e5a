"""``python -m bench.score method=NAME``: a user's observer on the leaderboard's tasks, ranked
among the shipped designs (:mod:`bench.studies.leaderboard`), whose rows are read from the
shipped leaderboard, never retrained (``--refresh`` reruns the tasks whose shipped rows another
code made)."""

from __future__ import annotations

import sys
import time
from pathlib import Path

import pandas as pd

from bench.config.registry import searchpath_from_argv
from bench.help import command_parser
from bench.records import ConfigError
from bench.store.results import load
from bench.studies.leaderboard import (
    SHIPPED,
    Entry,
    GridError,
    leaderboard,
    plan,
    run_jobs,
    scored_rows,
    seed_work_table,
)
from bench.studies.tasks import check_versions, select


def shipped_rows(path: Path) -> pd.DataFrame:
    """The shipped leaderboard's scored runs (``results/leaderboard/runs.csv``), or none."""
    if not (path / "runs.csv").is_file():
        return pd.DataFrame()
    return pd.read_csv(path / "runs.csv", low_memory=False)


def stale_tasks(shipped: pd.DataFrame, first_ids: dict[tuple[str, str], tuple[str, int, str]]) -> dict[str, list[str]]:
    """Per task, the shipped designs whose rows this code would not reproduce: the run id of
    their first job (its first setting and seed) differs from the shipped row's."""
    out: dict[str, list[str]] = {}
    for (task, entry), (setting, seed, rid) in first_ids.items():
        row = shipped[(shipped.task == task) & (shipped.entry == entry) & (shipped.setting.astype(str) == setting)
                      & (shipped.seed == seed)]
        if len(row) and row.run_id.iloc[-1] != rid:
            out.setdefault(task, []).append(entry)
    return out


def main(argv: list[str] | None = None) -> int:
    parser = command_parser("python -m bench.score", "Score an observer on the leaderboard's tasks and rank it "
                            "among every shipped design (read from the shipped leaderboard, not retrained).",
                            """examples:
  python -m bench.score method=mlp task=vanderpol
  python -m bench.score method=linear_kkl hydra.searchpath=[file://examples/conf] task=vanderpol,lorenz
  kkl-bench score method=my_observer hydra.searchpath=[file://$PWD/my_conf]        # every task

The method's search grid, if it has one, is search/NAME.yaml beside method/NAME.yaml (a mapping of
keys to lists of values, e.g. gamma: [1, 10, 100]); its setting is picked by validation, as for every
shipped design. Other overrides (method.KEY=VALUE, ...) apply to every run of it.
docs: docs/leaderboard.md""")
    parser.add_argument("--results-dir", help="where the runs and the leaderboard go (default outputs/score/NAME)")
    parser.add_argument("--shipped", default=str(Path("results") / "leaderboard"),
                        help="the shipped leaderboard to rank against (default results/leaderboard)")
    parser.add_argument("--refresh", action="store_true",
                        help="rerun the shipped designs on the tasks whose shipped rows another code made")
    parser.add_argument("overrides", nargs="*", help="method=NAME (required), task=A,B (default: every task), "
                        "hydra.searchpath=[...] and any other override for every run")
    args = parser.parse_intermixed_args(argv)
    start = time.perf_counter()
    method = [o.split("=", 1)[1] for o in args.overrides if o.startswith("method=")]
    names = [o.split("=", 1)[1] for o in args.overrides if o.startswith("task=")]
    extra = [o for o in args.overrides if not o.startswith(("method=", "task="))]
    try:
        if len(method) != 1 or not method[0]:
            raise ConfigError("method: give the observer to score, once: method=NAME")
        name = method[0]
        tasks = select([t for n in names for t in n.split(",") if t] or None, searchpath_from_argv(extra))
        entry = Entry(name, (f"method={name}", *(o for o in extra if o.startswith("method."))))
        if entry.name in {e.name for e in SHIPPED}:
            entry = Entry(f"{name} (yours)", entry.overrides)
        run_extra = [o for o in extra if not o.startswith("method.")]
        work_dir = Path(args.results_dir or Path("outputs") / "score" / name)
        mine = plan(tasks, [entry], work_dir, extra=run_extra)
        shipped = shipped_rows(Path(args.shipped))
        theirs = plan(tasks, SHIPPED, work_dir, extra=[o for o in run_extra if o.startswith("hydra.")], with_ids=True)
    except (ConfigError, GridError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    for line in check_versions({r.task: (int(r.task_version), str(r.task_digest)) for r in
                                shipped.drop_duplicates("task").itertuples()} if len(shipped) else {}, tasks):
        print(f"warning: {line}", file=sys.stderr)
    if not len(shipped):
        print(f"warning: no shipped leaderboard at {args.shipped} (run from the suite's folder, or give --shipped "
              f"DIR){'; the shipped designs are run as well (--refresh)' if args.refresh else f': {name} is ranked on its own'}",
              file=sys.stderr)
        stale = {t.name: ["every design"] for t in tasks} if args.refresh else {}
    else:
        stale = stale_tasks(shipped, theirs.first_ids)
        for task in tasks:
            if task.name not in set(shipped.task):
                stale[task.name] = ["every design"]
    for task, entries in stale.items():
        what = ("no shipped rows" if entries == ["every design"] else
                f"the shipped rows of {', '.join(entries)} were made by other code")
        print(f"[score] {task}: {what}" + ("; rerunning them (--refresh)" if args.refresh else
                                           "" if entries == ["every design"] else
                                           "; ranked against them as shipped (--refresh reruns them)"), file=sys.stderr)
    if args.refresh:
        seed_work_table(work_dir, Path(args.shipped).parent, tasks)
    entries = [*SHIPPED, entry]
    not_applicable = {**theirs.not_applicable, **mine.not_applicable}
    keep = shipped[shipped.task.isin([t.name for t in tasks])] if len(shipped) else shipped
    news, seconds = [], 0.0
    for n, task in enumerate(tasks, 1):  # one sweep per task: progress and a summary line per task
        jobs = [j for j in mine.jobs if j.task.name == task.name]
        if args.refresh and task.name in stale:
            jobs += [j for j in theirs.jobs if j.task.name == task.name]
            keep = keep[keep.task != task.name] if len(keep) else keep
        if jobs:
            print(f"[score] task {n} of {len(tasks)}, {task.label}: {len(jobs)} runs", file=sys.stderr, flush=True)
            took, code, ids = run_jobs(jobs, work_dir, run_extra)
            seconds += took
            if code == 2:
                return 2
            news.append(scored_rows(jobs, ids, load(work_dir)))
        new = pd.concat(news, ignore_index=True) if news else pd.DataFrame()
        board = leaderboard(pd.concat([keep, new], ignore_index=True), [task], entries, not_applicable)
        print(summary_line(board, task, entry), flush=True)
    new = pd.concat(news, ignore_index=True) if news else pd.DataFrame()
    board = leaderboard(pd.concat([keep, new], ignore_index=True), tasks, entries, not_applicable)
    from bench.commands.leaderboard import write_outputs

    write_outputs(work_dir, new, board, tasks, entries, seconds)
    print(f"[score] leaderboard.csv, REPORT.md and fig_leaderboard in {work_dir} ({time.perf_counter() - start:.0f} s)")
    return 0


def summary_line(board: pd.DataFrame, task, entry: Entry) -> str:  # noqa: ANN001 - a Task
    """The one line of a task: the observer's score, setting and rank, and the best design."""
    t = board[board.task == task.name].set_index("entry")
    if entry.name not in t.index:
        return f"[score] {task.label}: {entry.name} did not run"
    me = t.loc[entry.name]
    if me.status != "ok":
        return f"[score] {task.label}: {entry.name} {me.status} ({me.reason})"
    ranked = t[t.status == "ok"].sort_values("rank")
    tie = " (tied with the best)" if me.tied and me["rank"] > 1 else ""
    return (f"[score] {task.label}: {entry.name} score {me.score:.3g} ({me.setting}), rank {int(me['rank'])} "
            f"of {len(ranked)}{tie}; best {ranked.index[0]} {ranked.score.iloc[0]:.3g}")


if __name__ == "__main__":
    sys.exit(main())
