"""The leaderboard: tasks read and checked, one score, settings picked by validation, ranks and
ties by paired tests, n/a with a reason, and a user's observer scored as a user would."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from bench.records import ConfigError
from bench.studies.leaderboard import (
    SHIPPED,
    Entry,
    GridError,
    aggregate,
    leaderboard,
    pick,
    score,
    search_grid,
)
from bench.studies.tasks import Task, check_versions, read_task, select, tasks

ROOT = Path(__file__).resolve().parent.parent
TASK = Task("toy", 1, "a toy task", ("system=vanderpol",), (0, 1, 2, 3, 4), ("x2",))


def test_every_shipped_task_reads_and_names_the_issue_s_protocols() -> None:
    known = tasks()
    assert {"lorenz", "lorenz_noisy", "lorenz_noise_shift", "vanderpol", "duffing", "rossler", "vanderpol_multisine",
            "duffing_multisine", "bioreactor_multisine", "vanderpol_chirp", "duffing_chirp", "bioreactor_chirp",
            "qube", "qube_sim2real", "pendulum", "pendulum_sim2real", "hyperkkl_vanderpol", "lorenz_sigma1"} <= set(known)
    for task in known.values():
        assert task.doc and len(task.seeds) == 5 and task.version >= 1 and task.score_states


def test_a_bad_task_file_is_one_line_naming_the_key(tmp_path: Path) -> None:
    path = tmp_path / "mine.yaml"
    path.write_text("version: 1\nprotocl: [system=lorenz]\nseeds: [0]\nscore_states: [x1]\n")
    with pytest.raises(ConfigError, match=r"unknown key 'protocl' \(did you mean protocol\?\)"):
        read_task(path)
    path.write_text("version: 1\nprotocol: [system=lorenz, seed=3]\nseeds: [0]\nscore_states: [x1]\n")
    with pytest.raises(ConfigError, match="the seed, the method and the folder are the leaderboard's"):
        read_task(path)
    path.write_text("version: 0\nprotocol: []\nseeds: [0]\nscore_states: [x1]\n")
    with pytest.raises(ConfigError, match="version: must be an integer >= 1"):
        read_task(path)
    with pytest.raises(ConfigError, match=r"task=lorenzz: unknown task \(did you mean lorenz"):
        select(["lorenzz"])


def test_a_task_changed_without_a_new_version_is_caught() -> None:
    changed = Task("toy", 1, "new prose is fine", ("system=vanderpol", "noise=0.1"), TASK.seeds, TASK.score_states)
    assert Task("toy", 1, "other prose", TASK.protocol, TASK.seeds, TASK.score_states).digest() == TASK.digest()
    assert changed.digest() != TASK.digest()
    lines = check_versions({"toy": (1, TASK.digest())}, [changed])
    assert len(lines) == 1 and "give it version 2" in lines[0]
    bumped = Task("toy", 2, "", changed.protocol, TASK.seeds, TASK.score_states)
    assert check_versions({"toy": (1, TASK.digest())}, [bumped]) == []


def test_the_search_grids_are_read_from_the_method_s_search_file(tmp_path: Path) -> None:
    assert search_grid("wm") == [f"gamma={g}" for g in (1, 3, 10, 30, 100, 300, 1000)]
    assert search_grid("mlp") == [""]
    assert len(search_grid("ekf")) == 6
    (tmp_path / "search").mkdir()
    (tmp_path / "search" / "mine.yaml").write_text("method.ridge: [0.001, 0.1]\nmethod.k: [2]\n")
    assert search_grid("mine", [f"file://{tmp_path}"]) == ["method.k=2 method.ridge=0.001", "method.k=2 method.ridge=0.1"]
    (tmp_path / "search" / "bad.yaml").write_text("gamma: 3\n")
    with pytest.raises(GridError, match="must map each key to a non-empty list"):
        search_grid("bad", [f"file://{tmp_path}"])


def _rows(entry: str, scores: list[float], setting: str = "-", val: float = 1.0) -> list[dict]:
    return [{"task": "toy", "entry": entry, "setting": setting, "seed": s, "status": "ok", "val_mse": val,
             "score": v, "ratio_x2": v, "diverged": False} for s, v in enumerate(scores)]


def test_a_better_observer_ranks_above_the_mlp_a_worse_one_below_and_a_tie_reads_as_a_tie() -> None:
    rng = np.random.default_rng(0)
    mlp = 0.5 + 0.01 * rng.standard_normal(5)
    rows = pd.DataFrame(_rows("mlp", list(mlp)) + _rows("better", list(mlp - 0.2 + 0.001 * rng.standard_normal(5)))
                        + _rows("worse", list(mlp + 0.3)) + _rows("same", list(mlp + 0.01 * rng.standard_normal(5))))
    entries = [Entry("mlp", ("method=mlp",)), Entry("better", ("method=b",)), Entry("worse", ("method=w",)),
               Entry("same", ("method=s",)), Entry("none", ("method=n",))]
    board = leaderboard(rows, [TASK], entries, {("toy", "none"): "its estimate takes no input u"}).set_index("entry")
    assert board.loc["better", "rank"] == 1 and board.loc["better", "tied"]
    assert board.loc["mlp", "rank"] < board.loc["worse", "rank"] and not board.loc["worse", "tied"]
    assert not board.loc["mlp", "tied"]  # far from the better one
    assert board.loc["none", "status"] == "n/a" and "takes no input" in board.loc["none", "reason"]
    only = leaderboard(rows[rows.entry.isin(["mlp", "same"])], [TASK], entries[:1] + entries[3:4], {}).set_index("entry")
    assert only.tied.all()  # no paired test tells them apart: a tie
    agg = aggregate(board.reset_index())
    assert agg.entry.iloc[0] == "better" and set(agg.columns) >= {"mean_rank", "best_or_tied"}


def test_the_setting_is_picked_by_validation_never_by_the_test() -> None:
    rows = pd.DataFrame(_rows("wm", [0.1] * 5, "gamma=1", val=2.0) + _rows("wm", [0.9] * 5, "gamma=10", val=1.0)
                        + _rows("wm", [0.05] * 4, "gamma=100", val=0.5))  # gamma=100 lacks a seed
    setting, chosen, why = pick(rows, TASK.seeds)
    assert setting == "gamma=10" and why == "" and (chosen.score == 0.9).all()  # the test's best (gamma=1) is not picked


def test_the_score_is_the_mean_ratio_over_the_scored_states() -> None:
    row = {"rmse_x1": 1.0, "trivial_rmse_x1": 4.0, "rmse_x3": 3.0, "trivial_rmse_x3": 4.0, "rmse_x2": 100.0}
    assert score(row, ["x1", "x3"]) == pytest.approx((0.25 + 0.75) / 2)


def test_a_design_that_cannot_take_a_task_is_not_applicable_with_why(tmp_path: Path) -> None:
    from bench.studies.leaderboard import plan

    entries = [e for e in SHIPPED if e.name in ("mlp", "mlp-hyper", "wm")]
    todo = plan(select(["vanderpol_multisine", "vanderpol"]), entries, tmp_path)
    assert ("vanderpol", "mlp-hyper") not in todo.not_applicable  # an input mode: not listed without an input
    assert {(j.task.name, j.entry.name) for j in todo.jobs} == {
        ("vanderpol_multisine", "mlp"), ("vanderpol_multisine", "mlp-hyper"), ("vanderpol_multisine", "wm"),
        ("vanderpol", "mlp"), ("vanderpol", "wm")}
    assert sum(j.entry.name == "wm" and j.task.name == "vanderpol" for j in todo.jobs) == 7 * 5
    user = Entry("linear_kkl", ("method=linear_kkl",))
    sys.path.insert(0, str(ROOT / "examples"))
    try:
        mine = plan(select(["vanderpol_multisine"]), [user], tmp_path,
                    extra=[f"hydra.searchpath=[file://{ROOT / 'examples' / 'conf'}]"])
    finally:
        sys.path.remove(str(ROOT / "examples"))
    assert mine.jobs == [] and "takes no input u" in mine.not_applicable[("vanderpol_multisine", "linear_kkl")]


@pytest.mark.slow
def test_the_users_observer_is_scored_on_two_tasks_from_its_folder(tmp_path: Path) -> None:
    """examples/' ridge-regression KKL, scored as the docs say, on two tasks, at few epochs of the
    shipped designs (a leaderboard of its own first, standing in for the shipped one)."""
    env = {"PYTHONPATH": str(ROOT / "examples"), "PATH": "/usr/bin:/bin"}
    import os

    env = {**os.environ, **env}
    lb, work = tmp_path / "lb", tmp_path / "lbw"
    out = subprocess.run([sys.executable, "-m", "bench.leaderboard", "--results-dir", str(lb), "--work-dir", str(work),
                          "--task", "vanderpol", "--task", "duffing", "--design", "mlp", "--design", "ekf",
                          "train.epochs=3", "data.t_end=60", "data.m=400"], cwd=tmp_path, env=env,
                         capture_output=True, text=True)
    assert out.returncode == 0, out.stderr[-2000:]
    out = subprocess.run([sys.executable, "-m", "bench.score", "method=linear_kkl", "task=vanderpol,duffing",
                          f"hydra.searchpath=[file://{ROOT / 'examples' / 'conf'}]", "--shipped", str(lb),
                          "--results-dir", str(tmp_path / "mine"), "data.t_end=60", "data.m=400"],
                         cwd=tmp_path, env=env, capture_output=True, text=True)
    assert out.returncode == 0, out.stderr[-2000:]
    lines = [ln for ln in out.stdout.splitlines() if ln.startswith("[score] ") and "@v1" in ln]
    assert len(lines) == 2 and all("linear_kkl score" in ln and "rank" in ln for ln in lines), out.stdout
    board = pd.read_csv(tmp_path / "mine" / "leaderboard.csv")
    assert set(board.entry) == {"mlp", "ekf", "linear_kkl"} and (board.status == "ok").all()
    assert (tmp_path / "mine" / "REPORT.md").read_text().count("linear_kkl") >= 3


SHIPPED_BOARD = ROOT / "results" / "leaderboard"


@pytest.mark.skipif(not (SHIPPED_BOARD / "runs.csv").is_file(), reason="no shipped leaderboard")
@pytest.mark.parametrize("study, task", [("paper", "lorenz_noise_shift"), ("designs", "lorenz_sigma1"),
                                         ("inputs", "vanderpol_multisine"), ("qube", "qube"),
                                         ("double_pendulum", "pendulum")])
def test_the_leaderboard_s_numbers_are_the_study_s_where_both_ran_the_protocol(study: str, task: str) -> None:
    """Where a task's protocol is a study's, the shipped leaderboard's runs are the study's shipped
    runs (the same run ids), with the same numbers."""
    from bench.store.results import load

    board = pd.read_csv(SHIPPED_BOARD / "runs.csv", low_memory=False)
    mine = board[board.task == task]
    theirs = load(ROOT / "results" / study).set_index("run_id")
    shared = mine[mine.run_id.isin(theirs.index)]
    assert len(shared) >= 5, f"{task}: no run shared with results/{study}"
    for column in ("test_rmse", "val_mse"):
        assert np.allclose(shared[column].to_numpy(float), theirs.loc[shared.run_id, column].to_numpy(float),
                           rtol=1e-12, equal_nan=True), column


@pytest.mark.skipif(not (SHIPPED_BOARD / "leaderboard.csv").is_file(), reason="no shipped leaderboard")
def test_the_shipped_leaderboard_covers_every_task_and_design_and_is_this_protocol_s() -> None:
    board = pd.read_csv(SHIPPED_BOARD / "leaderboard.csv")
    known = tasks()
    assert set(board.task) == set(known)
    for name, t in board.groupby("task"):
        assert (t.task_digest == known[name].digest()).all() and (t.task_version == known[name].version).all()
        ok = t[t.status == "ok"]
        assert sorted(ok["rank"]) == list(range(1, len(ok) + 1)) and ok.tied.any()
        assert set(t.entry) >= {"mlp", "wm", "ekf"}
