"""``python -m bench.run -m hydra/launcher=batched ...``: batched training for a sweep.

The launcher composes every job's config once, prepares every distinct data set and trains all
networks that are not cached yet as stacks (:func:`bench.sweep.prefit`: one loop per
architecture, the stacks and their certificates spread over ``n_jobs`` processes), then runs the
jobs in the same processes, a few at a time, each as Hydra's basic launcher would run it
(:func:`run_sweep_job`, Hydra's ``run_job`` with fewer copies: the run directory with its
``.hydra`` files, the task, the row). Each job loads its network and certificate from the caches
and only evaluates and writes its row; the model-based filters' jobs of one method are estimated
together first, in one lockstep per process (``bench.pipeline.estimate_ahead``). The processes
are forked from this one (:mod:`bench.pool`): they start with its imports and the composed jobs.

Several sweeps of one process can be launched as one (:func:`bench.sweep.session`, used by
``bench.paper`` and the studies beside it): each sweep is first *planned* (checked, nothing run),
then the networks of all of them are trained together, one architecture's networks of every
sweep in the same stacks, and the jobs of every sweep then run together in two processes, each
sweep's launch collecting its own (:func:`submit_jobs`).
"""

import copy
import os
import sys
from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from hydra import version
from hydra._internal.config_loader_impl import get_overrides_dirname
from hydra.core.config_store import ConfigStore
from hydra.core.hydra_config import HydraConfig
from hydra.core.override_parser.overrides_parser import OverridesParser
from hydra.core.override_parser.types import OverrideType
from hydra.core.singleton import Singleton
from hydra.core.utils import (
    JobReturn,
    JobRuntime,
    JobStatus,
    _flush_loggers,
    configure_log,
    env_override,
    setup_globals,
)
from hydra.plugins.launcher import Launcher
from omegaconf import DictConfig, OmegaConf, open_dict, read_write

from bench.stages import stage


@dataclass
class BatchedLauncherConf:
    _target_: str = "hydra_plugins.kkl_batched_launcher.batched_launcher.BatchedLauncher"
    n_jobs: int = 2  # processes for training stacks and for the jobs
    max_stack: int = 128  # networks per stack


ConfigStore.instance().store(group="hydra/launcher", name="batched", node=BatchedLauncherConf,
                             provider="kkl-bench")

def _is_group(key: str, config_loader: Any) -> bool:
    return "/" in key or config_loader.repository.group_exists(key)


def split_jobs(config_loader: Any, job_overrides: Sequence[Sequence[str]],
               parsed_jobs: list[list[Any]] | None = None) -> Iterator[tuple[tuple[str, ...], list]]:
    """Each job's overrides, parsed once per distinct override (parsing costs ~0.6 ms an
    override), split into its config-group choices (as written) and its value overrides (each
    job's parsed overrides, in order, appended to ``parsed_jobs`` if given)."""
    parser = OverridesParser.create(config_loader=config_loader)
    parsed_lines: dict[str, Any] = {}
    for overrides in job_overrides:
        for line in overrides:
            if line not in parsed_lines:
                parsed_lines[line] = parser.parse_overrides([line])[0]
        parsed = [parsed_lines[line] for line in overrides]
        if parsed_jobs is not None:
            parsed_jobs.append(parsed)
        groups = tuple(o.input_line for o in parsed if _is_group(o.key_or_group, config_loader))
        yield groups, [o for o in parsed if not _is_group(o.key_or_group, config_loader)]


def compose_jobs(config_loader: Any, master: DictConfig, job_overrides: Sequence[Sequence[str]],
                 start: int) -> list[DictConfig]:
    """Every job's config. Hydra composes each job from scratch (about 0.2 s); jobs that differ
    only in plain values share one composition per choice of config groups, and get their values
    by typed assignment into a copy (the structured schema checks each type). A job with an
    override of another kind (a deletion) is composed by Hydra itself."""
    bases: dict[tuple[str, ...], DictConfig] = {}
    configs = []
    parsed_jobs: list[list[Any]] = []
    split = split_jobs(config_loader, job_overrides, parsed_jobs)
    for idx, (overrides, (groups, values)) in enumerate(zip(job_overrides, split), start=start):
        if any(o.type == OverrideType.DEL for o in values):
            cfg = config_loader.load_sweep_config(master, list(overrides))
        else:
            if groups not in bases:
                from bench.sweep import sweep_base

                bases[groups] = sweep_base(config_loader, master, groups)
            cfg = bases[groups].copy()
            for o in values:
                if o.type == OverrideType.ADD:
                    with open_dict(cfg):
                        OmegaConf.update(cfg, o.key_or_group, o.value(), merge=True)
                else:
                    OmegaConf.update(cfg, o.key_or_group, o.value(), merge=True)
        with open_dict(cfg):
            cfg.hydra.job.id = idx
            cfg.hydra.job.num = idx
            cfg.hydra.overrides.task = list(overrides)
            # as Hydra's composition sets it from all the job's overrides (the base knows its groups');
            # get_overrides_dirname is the function Hydra's config loader calls for it
            dirname = cfg.hydra.job.config.override_dirname
            cfg.hydra.job.override_dirname = get_overrides_dirname(
                overrides=[o for o in parsed_jobs[-1] if not o.is_hydra_override()], kv_sep=dirname.kv_sep,
                item_sep=dirname.item_sep, exclude_keys=dirname.exclude_keys)
        configs.append(cfg)
    return configs


class JobFailed(RuntimeError):
    """A job's exception, carried back from a worker process with its own type and message."""


# Jobs per task of the job phase: small enough that the processes finish together.
JOBS_PER_TASK = 4


def task_config(config: DictConfig) -> DictConfig:
    """The task's config as Hydra's ``run_job`` makes it, ``copy.deepcopy(config)`` and then
    ``del ["hydra"]``, without copying Hydra's node first: it is set aside (in place, and put
    back in its place) while the rest is copied. The same config, flags and metadata (tested); a
    third of the time (Hydra's node is two thirds of a job's config)."""
    content = config.__dict__.get("_content")
    if not isinstance(content, dict) or "hydra" not in content:  # not the layout this relies on
        task_cfg = copy.deepcopy(config)
        with read_write(task_cfg), open_dict(task_cfg):
            del task_cfg["hydra"]
        return task_cfg
    kept = dict(content)
    del content["hydra"]
    try:
        return copy.deepcopy(config)
    finally:
        content.clear()
        content.update(kept)


def run_sweep_job(task_function: Any, config: DictConfig, hydra_context: Any, spec: Any = None) -> JobReturn:
    """Hydra's ``run_job`` (``hydra.core.utils``) for a job of this launcher (``job_dir_key``
    ``hydra.sweep.dir``, ``job_subdir_key`` ``hydra.sweep.subdir``, logging configured): the same
    run directory, ``.hydra`` files (byte for byte, tested), logging, callbacks, environment and
    return value, with two of its four copies of the job's config left out. ``run_job`` copies
    Hydra's node into its singleton twice (before and after setting the output directory) and
    then deep-copies both that copy and the whole job config; here the singleton's copy is made
    once and its output directory set in place, and the returned Hydra config is the singleton's
    copy itself (this job owns it): about 4 ms of its 13 ms a job. The task's config is copied
    without Hydra's node (:func:`task_config`). The three YAML files are the text Hydra's
    ``_save_config`` writes, dumped on libyaml's emitter (``bench.run.yaml_text``: 1.6 ms a job
    against 3.9 ms). ``spec``, the job's spec as the sweeper checked it, is handed to the task
    (:func:`bench.sweep.checked_spec_for_job`), which then does not check the same config again."""
    callbacks = hydra_context.callbacks
    old_cwd = os.getcwd()
    hc = HydraConfig.instance()
    orig_hydra_cfg = hc.cfg
    hc.set_config(config)
    output_dir = os.path.abspath(os.path.join(str(OmegaConf.select(config, "hydra.sweep.dir")),
                                              str(OmegaConf.select(config, "hydra.sweep.subdir"))))
    for node in (config.hydra.runtime, hc.cfg.hydra.runtime):  # type: ignore[union-attr]
        with read_write(node), open_dict(node):
            node.output_dir = output_dir
    from bench.sweep import checked_spec_for_job

    chdir = False
    try:
        ret = JobReturn()
        task_cfg = task_config(config)
        ret.cfg = task_cfg
        hydra_cfg = hc.cfg
        ret.hydra_cfg = hydra_cfg
        ret.overrides = OmegaConf.to_container(config.hydra.overrides.task)  # type: ignore[assignment]
        Path(output_dir).mkdir(parents=True, exist_ok=True)
        chdir = hydra_cfg.hydra.job.chdir  # type: ignore[union-attr]
        if chdir is None:
            chdir = not version.base_at_least("1.2")
        if chdir:
            os.chdir(output_dir)
        ret.working_dir = output_dir if chdir else os.getcwd()
        configure_log(config.hydra.job_logging, config.hydra.verbose)
        if config.hydra.output_subdir is not None:  # as Hydra's _save_config, on the C emitter
            from bench.run import yaml_text

            hydra_output = Path(output_dir) / Path(config.hydra.output_subdir)
            hydra_output.mkdir(parents=True, exist_ok=True)
            for node, name in ((task_cfg, "config.yaml"), (hydra_cfg, "hydra.yaml"),
                               (config.hydra.overrides.task, "overrides.yaml")):
                with open(hydra_output / name, "w", encoding="utf-8") as fh:
                    fh.write(yaml_text(node))
        with env_override(hydra_cfg.hydra.job.env_set):  # type: ignore[union-attr]
            callbacks.on_job_start(config=config, task_function=task_function)
            try:
                with checked_spec_for_job(spec if not chdir else None):  # (a relative path moves with chdir)
                    ret.return_value = task_function(task_cfg)
                ret.status = JobStatus.COMPLETED
            except Exception as e:  # noqa: BLE001 - as run_job: the job's failure is its return value
                ret.return_value = e
                ret.status = JobStatus.FAILED
        ret.task_name = JobRuntime.instance().get("name")
        _flush_loggers()
        callbacks.on_job_end(config=config, job_return=ret)
        return ret
    finally:
        hc.cfg = orig_hydra_cfg
        if chdir:
            os.chdir(old_cwd)


def job_tasks(specs: list[Any], n_jobs: int) -> list[list[int]]:
    """The job phase's tasks (lists of job indices): the model-based filters' jobs of one method
    and system in ``n_jobs`` shares (each share estimated in one lockstep, ``bench.pipeline.
    estimate_ahead``), longest first; every other job in tasks of :data:`JOBS_PER_TASK`."""
    from methods.kalman_base import KalmanConfig

    lockstep: dict[tuple, list[int]] = {}
    others: list[int] = []
    for i, spec in enumerate(specs):
        if isinstance(spec.method, KalmanConfig):
            lockstep.setdefault((type(spec.method), spec.system.name), []).append(i)
        else:
            others.append(i)
    tasks = []
    for idx in lockstep.values():
        size = max(-(-len(idx) // n_jobs), 1)
        tasks += [idx[a:a + size] for a in range(0, len(idx), size)]
    tasks.sort(key=len, reverse=True)
    return tasks + [others[a:a + JOBS_PER_TASK] for a in range(0, len(others), JOBS_PER_TASK)]


def submit_jobs(plans: dict[tuple, Any], workers: Any) -> dict[tuple, list[Any]]:
    """Every planned sweep's job tasks (:func:`job_tasks`) submitted to ``workers`` at once, the
    model-based filters' lockstep shares (the longest tasks) first: no process waits at a sweep's
    end while the other finishes it. The futures of each sweep's tasks, by its plan's key."""
    from tqdm.auto import tqdm

    from methods.kalman_base import KalmanConfig

    tasks = [(key, task) for key, plan in plans.items() for task in job_tasks(plan.specs, workers.n_jobs)]
    tasks.sort(key=lambda kt: not isinstance(plans[kt[0]].specs[kt[1][0]].method, KalmanConfig))
    bar = tqdm(total=sum(len(task) for _, task in tasks), desc="jobs", unit="run", disable=None,
               leave=False, mininterval=0.5)  # on a terminal: every sweep's jobs, as they end

    def done(n: int) -> Any:
        def update(_future: Any) -> None:
            bar.update(n)
            if bar.n >= bar.total:
                bar.close()
        return update

    futures: dict[tuple, list[Any]] = {key: [] for key in plans}
    for key, task in tasks:
        futures[key].append(workers.submit(_run_jobs, key, task))
        futures[key][-1].add_done_callback(done(len(task)))
    return futures


def _run_jobs(key: tuple, indices: list[int]) -> list[tuple[int, bool, Any]]:
    """Run some jobs of the sweep ``key`` (its :class:`Plan` in :data:`bench.pool.SHARED`,
    inherited at fork) as Hydra's launchers run a job, the model-based filters among them
    estimated first in one lockstep; returns (index, completed, the task's return value or the
    job's exception) for each."""
    from bench.pipeline import estimate_ahead
    from bench.pool import SHARED
    from bench.sweep import pending
    from methods.kalman_base import KalmanConfig, forget_ahead

    plan = SHARED["plans"][key]  # a bench.sweep.Plan
    setup_globals()
    Singleton.set_state(plan.singleton_state)
    specs = [plan.specs[i] for i in indices]
    todo = list(pending(s for s in specs if isinstance(s.method, KalmanConfig)))
    if len(todo) > 1:
        estimate_ahead(todo)
    out = []
    for i in indices:
        with stage("hydra"):
            ret = run_sweep_job(plan.task_function, plan.job_configs[i], plan.hydra_context, plan.specs[i])
        if ret.status == JobStatus.COMPLETED:
            out.append((i, True, ret._return_value))
        else:
            exc = ret._return_value
            out.append((i, False, JobFailed(f"{type(exc).__name__}: {exc}")))
    forget_ahead()
    return out


class BatchedLauncher(Launcher):
    def __init__(self, n_jobs: int = 2, max_stack: int = 128) -> None:
        self.n_jobs = max(1, int(n_jobs))
        self.max_stack = int(max_stack)
        self.config: DictConfig | None = None
        self.task_function: Any = None
        self.hydra_context: Any = None
        self.job_configs: list[DictConfig] = []
        # (sweep dir, a job's overrides) -> its spec, as the suite's sweeper checked it
        self.checked: dict[tuple, Any] = {}

    def setup(self, *, hydra_context: Any, task_function: Any, config: DictConfig) -> None:
        self.config, self.task_function, self.hydra_context = config, task_function, hydra_context

    def launch(self, job_overrides: Sequence[Sequence[str]], initial_job_idx: int) -> Sequence[JobReturn]:  # noqa: E501
        from bench.sweep import current_session, plan_key, planned, planning, run_alone

        setup_globals()
        assert self.config is not None and self.hydra_context is not None
        Path(str(self.config.hydra.sweep.dir)).mkdir(parents=True, exist_ok=True)
        key = plan_key(self.config, job_overrides, initial_job_idx)
        if (s := planning()) is not None:  # recorded; the session trains, then launches again
            s.add(key, self._plan(job_overrides, initial_job_idx, s.specs))
            return [self._return(i, job_overrides[i], True, None) for i in range(len(job_overrides))]
        plan = planned(key)
        if plan is not None:  # trained by the session's prefit
            self.job_configs = plan.composed()
            session = current_session()
            if not session.jobs:  # the session's first sweep to run: every sweep's jobs start now
                session.jobs = submit_jobs(session.plans, session.workers)
            parts = [f.result() for f in session.jobs[key]]
        else:  # with the specs the sweeper checked: simulations start before the configs are composed
            plan = self._plan(job_overrides, initial_job_idx, self.checked)
            parts = run_alone(key, plan)
            self.job_configs = plan.composed()
        results = [r for part in parts for r in part]
        returns = []
        for i, completed, value in sorted(results, key=lambda r: r[0]):
            if not completed:
                print(f"error: job {i} ({' '.join(job_overrides[i])}) failed: {value}", file=sys.stderr)
            returns.append(self._return(i, job_overrides[i], completed, value))
        return returns

    def _plan(self, job_overrides: Sequence[Sequence[str]], initial_job_idx: int,
              checked: dict[tuple, Any] | None = None) -> Any:
        """Every job's config and checked spec (a bad input stops here: one line, exit 2), as a
        :class:`bench.sweep.Plan`. With every job's spec in ``checked`` (a session's, from its
        sweeper's check of the same jobs), the configs are composed later, when needed."""
        import functools

        from bench.config import ConfigError
        from bench.sweep import Plan, spec_of

        assert self.config is not None and self.hydra_context is not None
        sweep_dir = str(self.config.hydra.sweep.dir)
        known = [(checked or {}).get((sweep_dir, tuple(o))) for o in job_overrides]
        if all(spec is not None for spec in known):
            compose = functools.partial(compose_jobs, self.hydra_context.config_loader, self.config,
                                        job_overrides, initial_job_idx)
            return Plan([], known, self.hydra_context, self.task_function, Singleton.get_state(),
                        self.n_jobs, self.max_stack, compose)
        with stage("compose"):
            job_configs = compose_jobs(self.hydra_context.config_loader, self.config, job_overrides,
                                       initial_job_idx)
        try:
            specs = [spec_of(c) for c in job_configs]
        except ConfigError as exc:
            print(f"error: {exc}", file=sys.stderr)
            sys.exit(2)
        return Plan(job_configs, specs, self.hydra_context, self.task_function, Singleton.get_state(),
                    self.n_jobs, self.max_stack)

    def _return(self, i: int, overrides: Sequence[str], completed: bool, value: Any) -> JobReturn:
        ret = JobReturn()
        ret.cfg = self.job_configs[i] if i < len(self.job_configs) else None  # (not composed yet)
        ret.overrides = list(overrides)
        ret.status = JobStatus.COMPLETED if completed else JobStatus.FAILED
        ret.return_value = value  # a failed job's exception: Hydra raises it with its message
        return ret
