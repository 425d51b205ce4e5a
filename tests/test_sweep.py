"""Batched training equals training each network alone; the batched launcher writes the rows."""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest

from bench.config.registry import get_system
from bench.data.datasets import DataConfig, make_dataset
from bench.data.kkl import KKLFilter
from bench.store.results import load
from bench.training.train import TrainConfig
from methods.base import fit_together
from methods.mlp import MLPObserver
from methods.pon import PONObserver
from methods.sn import SNObserver
from methods.wm import WMObserver
from systems.vanderpol import VanDerPol
from tests.conftest import FAST, ROOT

CFG = DataConfig(t_end=50, burn_in=10, m=300, n_test=1, t_test=20).for_system(VanDerPol())
TRAIN = TrainConfig(epochs=6, batch_size=32)


@pytest.mark.parametrize("make", [
    lambda s, k, seed, i: WMObserver(s, k, seed, [8, 8], TRAIN, gamma=[1.0, 10.0, 100.0][i]),
    lambda s, k, seed, i: MLPObserver(s, k, seed, [8, 8], TRAIN),
    lambda s, k, seed, i: PONObserver(s, k, seed, [8, 8], TRAIN, weight=[0.0, 0.01, 0.1][i]),
])
def test_batched_training_equals_training_alone(make) -> None:
    system = get_system("lorenz")
    kkl = KKLFilter.from_config(system.kkl_A, system.kkl_B, CFG.dt)
    seeds = [0, 1, 2]
    datasets = [make_dataset(system, kkl, CFG, noise, 0.0, seed) for seed, noise in zip(seeds, [0, 1, 5])]
    alone = [make(system, kkl, seed, i) for i, seed in enumerate(seeds)]
    alone_reports = [obs.fit(d) for obs, d in zip(alone, datasets)]
    stacked = [make(system, kkl, seed, i) for i, seed in enumerate(seeds)]
    stacked_reports = fit_together(stacked, datasets, progress=False)
    for a, b, ra, rb in zip(alone, stacked, alone_reports, stacked_reports):
        for (Wa, ba), (Wb, bb) in zip(a.weights, b.weights):
            np.testing.assert_allclose(Wa, Wb, rtol=1e-7, atol=1e-9)
            np.testing.assert_allclose(ba, bb, rtol=1e-7, atol=1e-9)
        assert ra.train_mse == pytest.approx(rb.train_mse, rel=1e-7)
    # Different members really are different networks.
    assert not np.allclose(stacked[0].weights[0][0], stacked[1].weights[0][0])


@pytest.mark.parametrize("make", [
    lambda s, k, seed: MLPObserver(s, k, seed, [8, 8], TRAIN),
    lambda s, k, seed: WMObserver(s, k, seed, [8, 8], TRAIN, gamma=10.0),
    lambda s, k, seed: SNObserver(s, k, seed, [8, 8], TRAIN, gamma=10.0),
])
def test_a_diverging_member_fails_alone(make) -> None:
    """A network whose loss turns non-finite fails with its epoch; its stack-mates train on and
    end exactly as they would have alone."""
    import dataclasses

    system = get_system("lorenz")
    kkl = KKLFilter.from_config(system.kkl_A, system.kkl_B, CFG.dt)
    datasets = [make_dataset(system, kkl, CFG, 0.0, 0.0, seed) for seed in (0, 1)]
    blown = dataclasses.replace(datasets[1], x_train=datasets[1].x_train * 1e200)  # the loss overflows
    reports = fit_together([make(system, kkl, 0), make(system, kkl, 1)], [datasets[0], blown], progress=False)
    assert reports[0].error is None and reports[1].error == "non-finite training loss at epoch 0"
    alone = make(system, kkl, 0).fit(datasets[0])
    assert alone.train_mse == pytest.approx(reports[0].train_mse, rel=1e-9)
    with pytest.raises(FloatingPointError, match="non-finite training loss"):
        make(system, kkl, 1).fit(blown)  # alone, the failure is the fit's


@pytest.mark.slow
def test_batched_launcher_rows_match_single_runs(tmp_path) -> None:
    res = tmp_path / "res"
    sweep = [sys.executable, "-m", "bench.run", "-m", "hydra/launcher=batched", "gamma=1,10",
             "seed=0,1", *FAST, f"results_dir={res}", f"hydra.sweep.dir={tmp_path / 'sweep'}",
             f"hydra.launcher.run_ids_file={tmp_path / 'ids.json'}"]
    out = subprocess.run(sweep, cwd=ROOT, capture_output=True, text=True, timeout=600)
    assert out.returncode == 0, out.stderr
    assert "[prefit] training 4 networks" in out.stderr
    recorded = json.loads((tmp_path / "ids.json").read_text())  # each job's overrides and run id
    assert sorted(rid for _, rid in recorded.values()) == sorted(load(res).run_id)
    assert [o for o, _ in recorded.values()][0][:2] == ["gamma=1", "seed=0"]
    batched = load(res).set_index(["gamma", "seed"]).sort_index()
    single_res = tmp_path / "single"
    one = [sys.executable, "-m", "bench.run", "gamma=10", "seed=1", *FAST, f"results_dir={single_res}",
           f"hydra.run.dir={tmp_path / 'one'}"]
    assert subprocess.run(one, cwd=ROOT, capture_output=True, timeout=300).returncode == 0
    single = load(single_res).iloc[0]
    assert len(batched) == 4 and set(batched.status) == {"ok"}
    assert batched.loc[(10.0, 1)].run_id == single.run_id
    assert batched.loc[(10.0, 1)].train_mse == pytest.approx(single.train_mse, rel=1e-7)


@pytest.mark.slow
def test_filters_of_a_sweep_in_lockstep_match_single_runs(tmp_path) -> None:
    """The batched launcher estimates the EKF and UKF jobs of a sweep in lockstep: each row is
    the single run's (the timing apart), and its estimate's cost is the lockstep's share."""
    res = tmp_path / "res"
    args = [*FAST, "test_noise=0.3"]
    sweep = [sys.executable, "-m", "bench.run", "-m", "hydra/launcher=batched", "method=ekf,ukf",
             "seed=0,1,2,3", *args, f"results_dir={res}", f"hydra.sweep.dir={tmp_path / 'sweep'}"]
    out = subprocess.run(sweep, cwd=ROOT, capture_output=True, text=True, timeout=600)
    assert out.returncode == 0, out.stderr
    batched = load(res).set_index(["method", "seed"]).sort_index()
    assert len(batched) == 8 and set(batched.status) == {"ok"}
    for method in ("ekf", "ukf"):
        one = [sys.executable, "-m", "bench.run", f"method={method}", "seed=2", *args,
               f"results_dir={tmp_path / method}", f"hydra.run.dir={tmp_path / 'one' / method}"]
        assert subprocess.run(one, cwd=ROOT, capture_output=True, timeout=300).returncode == 0
        single = load(tmp_path / method).iloc[0]
        row = batched.loc[(method, 2)]
        assert row.run_id == single.run_id
        for col in ("test_rmse", "val_mse", "gen_mse", "rmse_x1", "rmse_x3"):
            assert row[col] == pytest.approx(single[col], rel=1e-10, nan_ok=True), col
        assert row.diverged == single.diverged
    # Each method's 4 jobs in two shares (one per process), each share one lockstep of 2 runs.
    counts = batched.groupby("method").estimate_seconds_per_step.value_counts()
    assert (batched.estimate_seconds_per_step > 0).all() and counts.eq(2).all() and len(counts) == 4


QUBE_MODEL = ["system=qube", "data.train_on=model", "data.m=600", "train.epochs=3", "data.test_files=[8]"]


@pytest.mark.parametrize("overrides", [[*FAST, "method=wm", "gamma=3"], [*FAST, "method=ekf"], QUBE_MODEL])
def test_the_prefits_simulations_are_the_data_sets_own(tmp_path, monkeypatch, overrides) -> None:
    """bench.sweep.batched.simulate_part puts a run's trajectories in the cache under the keys bench.data.datasets
    asks for: the run's data set (and a filter's validation trajectory) then simulates nothing."""
    from hydra import compose, initialize_config_dir

    import bench.data.datasets
    import bench.data.simulate
    from bench.config.registry import CONF_DIR
    from bench.config.spec import resolve
    from bench.pipeline.data import dataset_for, validation_trajectory
    from bench.sweep.batched import simulate_part

    with initialize_config_dir(config_dir=str(CONF_DIR), version_base="1.3"):
        spec = resolve(compose(config_name="config", overrides=[*overrides, f"results_dir={tmp_path}"]))
    bench.data.simulate._MEMORY.clear()  # what earlier tests simulated in this process
    for part in ("train", "test", "val"):
        simulate_part(spec, part)
    bench.data.simulate._MEMORY.clear()
    bench.data.datasets._DATASETS.clear()
    bench.data.datasets._TRAINING_PARTS.clear()

    def refuse(*args, **kwargs):  # noqa: ANN002, ANN003, ANN202
        raise AssertionError("simulated again: the prefit's cache key differs from the data set's")

    monkeypatch.setattr(bench.data.simulate, "_integrate", refuse)
    data = dataset_for(spec)
    validation_trajectory(spec)
    assert data.x_train.shape[0] > 0


def test_stacks_are_split_to_share_the_processes() -> None:
    """A group of networks is split (up to one stack per process) while one stack of it would
    take more than a process's share; small groups and the stack-size limit as documented."""
    from bench.sweep.batched import stack_chunks

    def sizes(groups, n_jobs=2, max_stack=128):
        chunks = stack_chunks({name: ([f"{name}{i}" for i in range(n)], cost) for name, (n, cost) in groups.items()},
                              n_jobs, max_stack)
        return sorted(len(c) for c in chunks)

    assert sizes({"wm": (35, 1.0)}) == [17, 18]  # alone: both processes
    assert sizes({"wm": (140, 1.0), "mlp": (20, 0.5), "pon": (20, 1.5)}) == [20, 20, 70, 70]
    assert sizes({"wm": (35, 1.0), "orth": (35, 2.3)}) == [17, 18, 35]  # orth alone is over a share
    assert sizes({"wm": (10, 1.0)}) == [10]  # the fixed part of a step dominates: not split
    assert sizes({"wm": (300, 1.0)}, max_stack=128) == [100, 100, 100]
    assert sizes({"wm": (35, 1.0)}, n_jobs=1) == [35]


def test_a_batched_command_line_starts_its_workers_server_before_hydra_does(monkeypatch) -> None:
    """``python -m bench.run -m hydra/launcher=batched ...`` starts its workers' server as it
    starts; any other command line (no sweep, another launcher or executor, one process) starts
    none."""
    import threading

    from bench.sweep import pool

    started = threading.Semaphore(0)
    monkeypatch.setattr(pool, "_start_server", started.release)
    for argv in (["gamma=1,10"], ["-m", "gamma=1,10"], ["hydra/launcher=batched"],
                 ["-m", "hydra/launcher=batched", "hydra.launcher.executor=submitit"],
                 ["-m", "hydra/launcher=batched", "hydra.launcher.n_jobs=1"]):
        pool.start_early(argv)
        assert not started.acquire(timeout=0.2), argv
    pool.start_early(["--multirun", "seed=0,1", "hydra/launcher=batched", "hydra.launcher.n_jobs=3"])
    assert started.acquire(timeout=5)


def test_a_bad_key_of_a_batched_command_line_is_one_line_with_the_server_started(tmp_path) -> None:
    """A batched command line that stops at a bad key, while the server it started early is still
    importing: exit 2 and one line on stderr, read to its end (the server, and anything it
    forked, would hold stderr open and write there: nothing does)."""
    out = _sweep(tmp_path, "gama=1,10")
    assert out.returncode == 2 and "did you mean gamma" in out.stderr
    assert len(out.stderr.strip().splitlines()) == 1, out.stderr
    assert not (tmp_path / "res" / "runs.csv").exists()


def _sweep(tmp_path, *args: str, env: dict | None = None, timeout: int = 600) -> subprocess.CompletedProcess:
    import os

    cmd = [sys.executable, "-m", "bench.run", "-m", "hydra/launcher=batched", *FAST, *args,
           f"results_dir={tmp_path / 'res'}", f"hydra.sweep.dir={tmp_path / 'sweep'}"]
    return subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True, timeout=timeout,
                          env={**os.environ, **(env or {})})


@pytest.mark.slow
def test_every_fork_of_a_sweep_is_from_a_single_threaded_process(tmp_path) -> None:
    """The workers are forked by a server process with one thread (BLAS pools limited): every fork
    of a sweep is logged with its thread count, and each is 1."""
    log = tmp_path / "forks.log"
    out = _sweep(tmp_path, "gamma=1,10", "seed=0,1,2", env={"KKL_FORK_LOG": str(log)})
    assert out.returncode == 0, out.stderr
    counts = [int(line.split()[1]) for line in log.read_text().splitlines()]
    assert len(counts) >= 2 and set(counts) == {1}
    assert len(load(tmp_path / "res")) == 6


@pytest.mark.slow
def test_a_bad_value_anywhere_in_a_batched_sweep_stops_it_before_any_row(tmp_path) -> None:
    """Every job is composed by Hydra and checked before anything runs: one line, exit 2, no table."""
    out = _sweep(tmp_path, "gamma=1,10,-3", "seed=0,1")
    assert out.returncode == 2
    errors = [line for line in out.stderr.splitlines() if line.startswith("error:")]
    assert len(errors) == 1 and "gamma" in errors[0] and "-3" in errors[0], out.stderr
    assert not (tmp_path / "res" / "runs.csv").exists()


@pytest.mark.slow
def test_a_batched_jobs_hydra_files_are_hydras_composition(tmp_path) -> None:
    """A batched job's .hydra/config.yaml is the config Hydra composes for that job's overrides."""
    from hydra import compose, initialize_config_dir
    from omegaconf import OmegaConf

    import bench.config.schema  # noqa: F401 - registers the structured-config schema
    from bench.config.registry import CONF_DIR

    out = _sweep(tmp_path, "gamma=3,30", "seed=1")
    assert out.returncode == 0, out.stderr
    job = tmp_path / "sweep" / "1"
    overrides = OmegaConf.to_container(OmegaConf.load(job / ".hydra" / "overrides.yaml"))
    assert "gamma=30" in overrides
    with initialize_config_dir(config_dir=str(CONF_DIR), version_base="1.3"):
        composed = compose(config_name="config", overrides=[o for o in overrides if not o.startswith("hydra")])
    written = OmegaConf.load(job / ".hydra" / "config.yaml")
    assert OmegaConf.to_container(written) == OmegaConf.to_container(composed)
    hydra_cfg = OmegaConf.load(job / ".hydra" / "hydra.yaml").hydra
    assert hydra_cfg.job.num == 1 and "gamma=30" in hydra_cfg.job.override_dirname.split(",")


@pytest.mark.slow
def test_killing_the_launcher_alone_leaves_no_worker_and_no_later_row(tmp_path) -> None:
    """kill -9 of the launcher mid-sweep (its workers untouched): every worker is gone within
    seconds and the table gets no row after the launcher's death."""
    import os
    import signal
    import time

    cmd = [sys.executable, "-m", "bench.run", "-m", "hydra/launcher=batched", "gamma=1,3,10,30",
           "seed=0,1,2", *FAST, "train.epochs=1000", f"results_dir={tmp_path / 'res'}",
           f"hydra.sweep.dir={tmp_path / 'sweep'}"]
    proc = subprocess.Popen(cmd, cwd=ROOT, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    deadline = time.time() + 300
    workers: set[int] = set()
    while time.time() < deadline and proc.poll() is None:
        workers |= _descendants(proc.pid)
        if len(workers) >= 3:  # the workers' server and two workers
            break
        time.sleep(0.2)
    time.sleep(4.0)  # mid-sweep
    workers |= _descendants(proc.pid)
    assert proc.poll() is None and workers, "the sweep ended before it could be killed"
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait()
    table = tmp_path / "res" / "runs.csv"
    rows_at_kill = len(load(table)) if table.exists() else 0
    time.sleep(5)
    alive = [pid for pid in workers if _alive(pid)]
    assert not alive, f"workers outlived their launcher: {alive}"
    assert (len(load(table)) if table.exists() else 0) == rows_at_kill


def _descendants(pid: int) -> set[int]:
    """Every process below ``pid`` (from /proc)."""
    import os

    children: dict[int, list[int]] = {}
    for entry in os.listdir("/proc"):
        if entry.isdigit():
            try:
                with open(f"/proc/{entry}/stat") as fh:
                    ppid = int(fh.read().rsplit(")", 1)[1].split()[1])
            except (OSError, ValueError, IndexError):
                continue
            children.setdefault(ppid, []).append(int(entry))
    out, todo = set(), [pid]
    while todo:
        for child in children.get(todo.pop(), []):
            out.add(child)
            todo.append(child)
    return out


def _alive(pid: int) -> bool:
    try:
        with open(f"/proc/{pid}/stat") as fh:
            return fh.read().rsplit(")", 1)[1].split()[0] != "Z"
    except OSError:
        return False


@pytest.mark.slow
def test_a_batched_sweep_through_submitits_local_executor_gives_the_local_workers_rows(tmp_path) -> None:
    """executor=submitit (every task a submitit job; cluster=local is submitit's local executor, the
    code path of SLURM) writes the rows the local workers write, the timings apart."""
    args = ["gamma=1,10", "seed=0,1"]
    local = _sweep(tmp_path / "local", *args)
    assert local.returncode == 0, local.stderr
    cluster = _sweep(tmp_path / "submitit", *args, "hydra.launcher.executor=submitit",
                     "hydra.launcher.submitit.cluster=local", timeout=900)
    assert cluster.returncode == 0, cluster.stderr
    assert list((tmp_path / "submitit" / "sweep" / ".submitit").iterdir())  # it did go through submitit
    a = load(tmp_path / "local" / "res").set_index(["gamma", "seed"]).sort_index()
    b = load(tmp_path / "submitit" / "res").set_index(["gamma", "seed"]).sort_index()
    assert len(a) == 4 and list(a.run_id) == list(b.run_id)
    for col in ("train_mse", "val_mse", "test_rmse", "lip_sdp", "lip_exact", "bound"):
        np.testing.assert_array_equal(a[col].to_numpy(), b[col].to_numpy(), err_msg=col)


def test_a_jobs_file_sweep_with_a_key_replaced_runs_each_job_once(run_cli, fast_overrides, tmp_path) -> None:
    """``hydra.sweeper.jobs_file`` lists the jobs; a key given on the command line replaces the
    listed jobs' value, and the jobs that then coincide run once."""
    jobs = tmp_path / "jobs.yaml"
    jobs.write_text("- [gamma=1, seed=0]\n- [gamma=10, seed=0]\n- [gamma=10, seed=1]\n")
    assert run_cli("-m", *fast_overrides, "lipschitz.exact=false", f"hydra.sweeper.jobs_file={jobs}",
                   "gamma=3") == 0
    df = load(tmp_path / "res")
    assert sorted(zip(df.gamma, df.seed)) == [(3.0, 0), (3.0, 1)]


@pytest.mark.slow
def test_a_sweep_killed_twenty_times_at_random_points_ends_with_every_run_once(tmp_path) -> None:
    """Fault injection: a batched sweep is killed (SIGKILL; the launcher alone or its whole
    group, alternately) at a random moment, 20 times, each time rerun; after every kill no
    worker is left and the table parses; at the end every run stands once, ok, with exactly one
    ok row in the file and no line set aside."""
    import csv
    import os
    import random
    import signal
    import time

    rng = random.Random(0)
    res = tmp_path / "res"
    table = res / "runs.csv"
    cmd = [sys.executable, "-m", "bench.run", "-m", "hydra/launcher=batched", "gamma=1,10", "seed=0,1,2",
           *FAST, "lipschitz.exact=false", f"results_dir={res}", f"hydra.sweep.dir={tmp_path / 'sweep'}"]
    for attempt in range(20):
        proc = subprocess.Popen(cmd, cwd=ROOT, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                                start_new_session=True)
        end = time.time() + rng.uniform(0.5, 9.0)
        seen: set[int] = set()
        while time.time() < end and proc.poll() is None:
            seen |= _descendants(proc.pid)
            time.sleep(0.1)
        if proc.poll() is None:
            if attempt % 2:
                os.kill(proc.pid, signal.SIGKILL)  # the launcher alone
            else:
                os.killpg(proc.pid, signal.SIGKILL)  # the whole group
        proc.wait()
        deadline = time.time() + 20
        while time.time() < deadline and any(_alive(p) for p in seen):
            time.sleep(0.2)
        assert not [p for p in seen if _alive(p)], f"attempt {attempt}: workers outlived the launcher"
        if table.exists():
            load(table)  # every row parses
    out = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True, timeout=600)
    assert out.returncode == 0, out.stderr[-2000:]
    final = load(table)
    assert len(final) == 6 and final.run_id.is_unique and set(final.status) == {"ok"}
    with open(table, newline="") as fh:
        rows = list(csv.DictReader(fh))
    ok = [r["run_id"] for r in rows if r["status"] == "ok"]
    assert sorted(ok) == sorted(final.run_id), "an ok run was run (and written) twice"
    assert not (res / "runs.csv.rejected").exists()


def test_run_tasks_keep_a_group_selection_together_and_parses_are_shared() -> None:
    """The job phase's tasks hold jobs of one group selection (at most JOBS_PER_RUN_TASK), the
    model-based filters apart; ``expand`` gives the same jobs with a shared parse cache."""
    from types import SimpleNamespace

    from bench.sweep.batched import JOBS_PER_RUN_TASK, expand, job_tasks

    specs = [SimpleNamespace(method=SimpleNamespace(lockstep=False)) for _ in range(80)]
    selections = [("system=a",) if i % 3 else ("system=b",) for i in range(80)]
    tasks = job_tasks(specs, 2, selections)
    assert sorted(i for task, _ in tasks for i in task) == list(range(80))
    assert all(len({selections[i] for i in task}) == 1 and len(task) <= JOBS_PER_RUN_TASK for task, _ in tasks)
    assert [len(task) for task, _ in tasks] == sorted((len(task) for task, _ in tasks), reverse=True)
    few = job_tasks(specs[:5], 2, [("method=pf",)] * 5)  # a few long jobs of one selection: on both processes
    assert sorted(len(task) for task, _ in few) == [2, 3]
    cache: dict = {}
    lines = ["gamma=1,10", "seed=0,1,2", "system=vanderpol"]
    assert expand(lines, cache) == expand(lines) == expand(lines, cache)
    assert len(expand(lines)) == 6 and set(cache) == set(lines)


def test_the_prefit_counts_in_words() -> None:
    from bench.sweep.batched import counted

    assert [counted(1, "stack"), counted(2, "stack"), counted(1, "process", "processes"),
            counted(2, "process", "processes")] == ["1 stack", "2 stacks", "1 process", "2 processes"]
