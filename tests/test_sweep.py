"""Batched training equals training each network alone; the batched launcher writes the rows."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest

from bench.data import DataConfig, make_dataset
from bench.kkl import KKLFilter
from bench.registry import get_system
from bench.results import load
from bench.train import TrainConfig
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


def test_batched_launcher_rows_match_single_runs(tmp_path) -> None:
    res = tmp_path / "res"
    sweep = [sys.executable, "-m", "bench.run", "-m", "hydra/launcher=batched", "gamma=1,10",
             "seed=0,1", *FAST, f"results_dir={res}", f"hydra.sweep.dir={tmp_path / 'sweep'}"]
    out = subprocess.run(sweep, cwd=ROOT, capture_output=True, text=True, timeout=600)
    assert out.returncode == 0, out.stderr
    assert "[prefit] training 4 networks" in out.stderr
    batched = load(res).set_index(["gamma", "seed"]).sort_index()
    single_res = tmp_path / "single"
    one = [sys.executable, "-m", "bench.run", "gamma=10", "seed=1", *FAST, f"results_dir={single_res}",
           f"hydra.run.dir={tmp_path / 'one'}"]
    assert subprocess.run(one, cwd=ROOT, capture_output=True, timeout=300).returncode == 0
    single = load(single_res).iloc[0]
    assert len(batched) == 4 and set(batched.status) == {"ok"}
    assert batched.loc[(10.0, 1)].run_id == single.run_id
    assert batched.loc[(10.0, 1)].train_mse == pytest.approx(single.train_mse, rel=1e-7)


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


def test_the_launchers_job_runner_writes_what_hydras_run_job_writes(tmp_path) -> None:
    """run_sweep_job (fewer copies of the config) against Hydra's run_job on the same job: the
    same .hydra files byte for byte, the same job log, return value, configs and directories."""
    import copy

    from hydra import compose, initialize_config_dir
    from hydra.core.hydra_config import HydraConfig
    from hydra.core.utils import JobStatus, run_job
    from hydra.types import HydraContext, RunMode
    from omegaconf import OmegaConf, open_dict

    import bench.schema  # noqa: F401 - the structured schema the config names
    from bench.registry import CONF_DIR
    from hydra_plugins.kkl_batched_launcher.batched_launcher import run_sweep_job

    with initialize_config_dir(config_dir=str(CONF_DIR), version_base="1.3"):
        cfg = compose(config_name="config", overrides=["gamma=3", "seed=2"], return_hydra_config=True)
        with open_dict(cfg):
            cfg.hydra.mode = RunMode.MULTIRUN
            cfg.hydra.sweep.dir = str(tmp_path / "sweep")
            cfg.hydra.job.num, cfg.hydra.job.id = 7, 7
            cfg.hydra.job.name = "job"
            cfg.hydra.overrides.task = ["gamma=3", "seed=2"]
        from hydra._internal.callbacks import Callbacks

        context = HydraContext(config_loader=None, callbacks=Callbacks(cfg))  # type: ignore[arg-type]
        HydraConfig.instance().set_config(cfg)

        def task(task_cfg):  # noqa: ANN001, ANN202
            (tmp_path / "seen.yaml").write_text(OmegaConf.to_yaml(task_cfg) + HydraConfig.get().runtime.output_dir)
            return float(task_cfg.gamma) + HydraConfig.get().job.num

        outputs = []
        for runner in ("hydra", "ours"):
            job = copy.deepcopy(cfg)
            if runner == "hydra":
                ret = run_job(task_function=task, config=job, job_dir_key="hydra.sweep.dir",
                              job_subdir_key="hydra.sweep.subdir", hydra_context=context)
            else:
                ret = run_sweep_job(task, job, context)
            run_dir = tmp_path / "sweep" / "7"
            files = {p.name: p.read_bytes() for p in sorted((run_dir / ".hydra").iterdir())}
            outputs.append((ret.status, ret.return_value, OmegaConf.to_yaml(ret.cfg), OmegaConf.to_yaml(ret.hydra_cfg),
                            ret.overrides, ret.working_dir, ret.task_name, files, (tmp_path / "seen.yaml").read_text(),
                            sorted(p.name for p in run_dir.iterdir()),
                            # the task's config (copied without Hydra's node), its flags and metadata, and
                            # the job's own config afterwards (Hydra's node back in its place)
                            ret.cfg._metadata, ret.cfg._get_flag("struct"), ret.cfg._get_flag("readonly"),
                            OmegaConf.get_type(ret.cfg), list(ret.cfg), list(job), OmegaConf.to_yaml(job)))
            import shutil

            shutil.rmtree(tmp_path / "sweep")
    assert outputs[0][0] == JobStatus.COMPLETED and outputs[0][1] == 10.0
    assert sorted(outputs[0][7]) == ["config.yaml", "hydra.yaml", "overrides.yaml"]
    assert outputs[0] == outputs[1]


def test_a_batched_job_hands_its_checked_spec_to_its_task(tmp_path) -> None:
    """run_sweep_job's spec is what bench.sweep.checked_spec returns while the task runs (the
    task then does not check the same config again), not before or after it, and not when the
    job changes its working directory (a relative results_dir would move)."""
    import copy

    from hydra import compose, initialize_config_dir
    from hydra._internal.callbacks import Callbacks
    from hydra.core.hydra_config import HydraConfig
    from hydra.types import HydraContext, RunMode
    from omegaconf import open_dict

    import bench.schema  # noqa: F401
    from bench.registry import CONF_DIR
    from bench.sweep import checked_spec
    from hydra_plugins.kkl_batched_launcher.batched_launcher import run_sweep_job

    spec = object()
    with initialize_config_dir(config_dir=str(CONF_DIR), version_base="1.3"):
        cfg = compose(config_name="config", overrides=["gamma=3"], return_hydra_config=True)
        with open_dict(cfg):
            cfg.hydra.mode = RunMode.MULTIRUN
            cfg.hydra.sweep.dir = str(tmp_path / "sweep")
            cfg.hydra.job.num, cfg.hydra.job.id = 1, 1
            cfg.hydra.job.name = "job"
        context = HydraContext(config_loader=None, callbacks=Callbacks(cfg))  # type: ignore[arg-type]
        seen = []
        for chdir in (False, True):
            job = copy.deepcopy(cfg)
            with open_dict(job):
                job.hydra.job.chdir = chdir
            HydraConfig.instance().set_config(job)
            ret = run_sweep_job(lambda _cfg: seen.append(checked_spec()), job, context, spec)
            assert ret.return_value is None and checked_spec() is None
    assert seen[0] is spec and seen[1] is None


QUBE_MODEL = ["system=qube", "data.train_on=model", "data.m=600", "train.epochs=3", "data.test_files=[8]"]


@pytest.mark.parametrize("overrides", [[*FAST, "method=wm", "gamma=3"], [*FAST, "method=ekf"], QUBE_MODEL])
def test_the_prefits_simulations_are_the_data_sets_own(tmp_path, monkeypatch, overrides) -> None:
    """bench.sweep.simulate_part puts a run's trajectories in the cache under the keys bench.data
    asks for: the run's data set (and a filter's validation trajectory) then simulates nothing."""
    from hydra import compose, initialize_config_dir

    import bench.data
    import bench.simulate
    from bench.config import resolve
    from bench.data import dataset_for, validation_trajectory
    from bench.registry import CONF_DIR
    from bench.sweep import simulate_part

    with initialize_config_dir(config_dir=str(CONF_DIR), version_base="1.3"):
        spec = resolve(compose(config_name="config", overrides=[*overrides, f"results_dir={tmp_path}"]))
    bench.simulate._MEMORY.clear()  # what earlier tests simulated in this process
    for part in ("train", "test", "val"):
        simulate_part(spec, part)
    bench.simulate._MEMORY.clear()
    bench.data._DATASETS.clear()
    bench.data._TRAINING_PARTS.clear()

    def refuse(*args, **kwargs):  # noqa: ANN002, ANN003, ANN202
        raise AssertionError("simulated again: the prefit's cache key differs from the data set's")

    monkeypatch.setattr(bench.simulate, "_integrate", refuse)
    data = dataset_for(spec)
    validation_trajectory(spec)
    assert data.x_train.shape[0] > 0


def test_stacks_are_split_to_share_the_processes() -> None:
    """A group of networks is split (up to one stack per process) while one stack of it would
    take more than a process's share; small groups and the stack-size limit as documented."""
    from bench.sweep import stack_chunks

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


def test_a_session_trains_its_sweeps_together_and_writes_their_rows(tmp_path) -> None:
    """bench.paper's sweeps as one session: planned, their networks trained in one prefit (a
    network two sweeps share trained once), then run; each row equals the one its sweep writes
    alone (timings apart). A bad input in a later sweep stops the session before any run."""
    script = ("import sys; from pathlib import Path; from bench.paper import run_sweeps; "
              "seconds, code = run_sweeps(Path(sys.argv[1]), sys.argv[2].split(','), sys.argv[3:]); "
              "print(sorted(seconds), file=sys.stderr); sys.exit(code)")
    work = tmp_path / "work"
    out = subprocess.run([sys.executable, "-c", script, str(work), "smoke,fig1", *FAST], cwd=ROOT,
                         capture_output=True, text=True, timeout=600)
    assert out.returncode == 0, out.stderr
    # fig1's network (gamma 10, seed 0, noiseless) is one of smoke's four
    assert out.stderr.count("[prefit] training") == 1 and "[prefit] training 4 networks" in out.stderr
    assert "['jobs', 'training']" in out.stderr
    together = load(work)
    assert sorted(together.experiment) == ["fig1", "smoke", "smoke", "smoke", "smoke"]
    alone_res = tmp_path / "alone"
    sweep = [sys.executable, "-m", "bench.run", "-m", "+experiment=smoke", "hydra/launcher=batched", *FAST,
             f"results_dir={alone_res}", f"hydra.sweep.dir={tmp_path / 'sweep'}"]
    assert subprocess.run(sweep, cwd=ROOT, capture_output=True, timeout=600).returncode == 0
    alone = load(alone_res).set_index("run_id").sort_index()
    smoke = together[together.experiment == "smoke"].set_index("run_id").sort_index()
    assert list(smoke.index) == list(alone.index)
    for col in ("train_mse", "val_mse", "test_rmse", "gen_mse", "lip_sdp", "lip_exact", "bound"):
        np.testing.assert_allclose(smoke[col].to_numpy(float), alone[col].to_numpy(float), rtol=1e-9, err_msg=col)
    fig1 = together[together.experiment == "fig1"].iloc[0]
    twin = smoke[(smoke.gamma == 10.0) & (smoke.seed == 0)].iloc[0]
    assert fig1.train_mse == twin.train_mse and fig1.fit_seconds == twin.fit_seconds  # one fit

    conf = tmp_path / "conf" / "experiment"
    conf.mkdir(parents=True)
    (conf / "bad.yaml").write_text("# @package _global_\nexperiment: bad\ngamma: -1.0\n")
    fresh = tmp_path / "fresh"
    out = subprocess.run([sys.executable, "-c", script, str(fresh), "smoke,bad", *FAST,
                          f"hydra.searchpath=[file://{tmp_path / 'conf'}]"], cwd=ROOT,
                         capture_output=True, text=True, timeout=600)
    assert out.returncode == 2, out.stderr
    assert [line for line in out.stderr.splitlines() if line.startswith("error:")] == [
        line for line in out.stderr.splitlines() if "gamma" in line and line.startswith("error:")]
    assert "[prefit]" not in out.stderr and not (fresh / "runs.csv").exists()


PLAN_ALL = """
import sys
from pathlib import Path
from bench.paper import _run_cli
from bench.registry import options
from omegaconf import OmegaConf, open_dict
from bench.run import cli, yaml_text
from bench.identity import run_id
from bench.sweep import session, spec_of
work = Path(sys.argv[1])
with session() as s:
    for name in sorted(options("experiment")):
        code = _run_cli(cli, ["-m", f"+experiment={name}", "hydra/launcher=batched", f"results_dir={work}",
                              f"hydra.sweep.dir={work}/multirun/{name}"])
        assert code == 0, (name, code)
    s.planning = False
    n = 0
    for plan in s.plans.values():
        assert not plan.job_configs  # composed only when needed
        configs = plan.composed()
        assert len(configs) == len(plan.specs)
        for config in (configs[0], configs[-1]):  # the launcher's YAML files, as Hydra writes them
            task = config.copy()
            with open_dict(task):
                del task["hydra"]
            for node in (task, config.hydra, config.hydra.overrides.task):
                assert yaml_text(node) == OmegaConf.to_yaml(node)
        for config, spec in zip(configs, plan.specs):
            again = spec_of(config)
            assert again.resolved() == spec.resolved() and run_id(again) == run_id(spec), spec.resolved()
            assert (again.results_dir, again.cache_dir, again.force) == (spec.results_dir, spec.cache_dir, spec.force)
            n += 1
print(len(s.plans), n)
"""


def test_a_sessions_checked_specs_are_the_composed_jobs_specs(tmp_path) -> None:
    """A session plans each sweep with the specs its sweeper checked (from the jobs' plain run
    configs) and composes the jobs' configs later: for every experiment the suite ships, each
    job's spec from its composed config is the checked one, field for field; and the YAML files
    the launcher writes on libyaml's emitter (first and last job of each) are OmegaConf's text."""
    from bench.registry import options

    out = subprocess.run([sys.executable, "-c", PLAN_ALL, str(tmp_path)], cwd=ROOT, capture_output=True,
                         text=True, timeout=600)
    assert out.returncode == 0, out.stderr[-3000:]
    plans, jobs = map(int, out.stdout.split())
    assert plans == len(options("experiment")) and jobs > 2000


@pytest.mark.parametrize("jobs", [
    [["gamma=1", "seed=2"], ["gamma=3", "seed=2", "data.m=200"]],
    [["+experiment=fig2", "method=wm", "noise=0.1", "gamma=10", "seed=1"], ["method=ekf", "seed=0"]],
])
def test_the_launchers_job_configs_are_hydras(jobs) -> None:
    """compose_jobs (one composition per choice of config groups, the values set into a copy)
    gives each job the config Hydra's own per-job composition (load_sweep_config) gives, Hydra's
    node included (its override_dirname from all the job's overrides, for example)."""
    from hydra import initialize_config_dir
    from hydra.core.global_hydra import GlobalHydra
    from hydra.types import RunMode
    from omegaconf import OmegaConf, open_dict

    import bench.schema  # noqa: F401 - the structured schema the config names
    from bench.registry import CONF_DIR
    from hydra_plugins.kkl_batched_launcher.batched_launcher import compose_jobs
    from hydra_plugins.kkl_batched_launcher.fast_sweeper import job_run_configs

    with initialize_config_dir(config_dir=str(CONF_DIR), version_base="1.3"):
        loader = GlobalHydra.instance().config_loader()
        master = loader.load_configuration(config_name="config", overrides=["hydra/launcher=batched"],
                                           run_mode=RunMode.MULTIRUN)
        # the sweeper's check first (as a sweep runs), then the launcher's configs, which copy the
        # compositions the check made: one per choice of config groups, and left unchanged by it
        calls = []
        compose = loader.load_sweep_config
        loader.load_sweep_config = lambda *a, **k: calls.append(a) or compose(*a, **k)
        try:
            checked = list(job_run_configs(loader, master, jobs))
            ours = compose_jobs(loader, master, jobs, 3)
        finally:
            loader.load_sweep_config = compose
        assert len(calls) == len({tuple(o for o in job if o.split("=")[0] in ("method", "+experiment"))
                                  for job in jobs})
        assert [c["seed"] for c in checked] == [int(o.split("=")[1]) for job in jobs for o in job if o.startswith("seed=")]
        for idx, (job, cfg) in enumerate(zip(jobs, ours, strict=True), start=3):
            theirs = loader.load_sweep_config(master, list(job))
            with open_dict(theirs):
                theirs.hydra.job.id, theirs.hydra.job.num = idx, idx
            assert OmegaConf.to_yaml(cfg) == OmegaConf.to_yaml(theirs)
            assert cfg.hydra.job.override_dirname  # (the values' overrides are in it)
