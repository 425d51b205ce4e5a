"""``hydra/launcher=batched``: a sweep's networks trained as stacks, then its jobs run.

Written as Hydra's own joblib launcher is: ``setup`` keeps the context, ``launch`` hands the
jobs to :func:`bench.sweep.batched.run_batched`, which composes each job with Hydra's
``load_sweep_config``, checks them all, trains the networks the jobs need in stacks, and runs
each job with Hydra's ``run_job`` in a worker process.
"""


import sys
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Optional

from hydra.core.config_store import ConfigStore
from hydra.core.utils import JobReturn, JobStatus, setup_globals
from hydra.plugins.launcher import Launcher
from omegaconf import DictConfig


@dataclass
class BatchedLauncherConf:
    _target_: str = "hydra_plugins.kkl_batched_launcher.batched_launcher.BatchedLauncher"
    n_jobs: int = 2  # worker processes (stacks, certificates, jobs)
    max_stack: int = 128  # networks per stack
    # where the tasks run: "local" (worker processes here) or "submitit" (a job each: SLURM, or
    # submitit's local executor with submitit.cluster=local)
    executor: str = "local"
    # submitit's folder (default: the sweep's .submitit), cluster (slurm, local) and parameters
    submitit: dict = field(default_factory=lambda: {"folder": None, "cluster": "slurm", "params": {}})
    # a JSON file the launcher writes once every job is checked: each job's overrides and run id
    # (what a study collects: the rows of the runs its sweep made)
    run_ids_file: Optional[str] = None  # noqa: UP045 - OmegaConf's structured configs read Optional


ConfigStore.instance().store(group="hydra/launcher", name="batched", node=BatchedLauncherConf,
                             provider="kkl-bench")


class BatchedLauncher(Launcher):
    # Every job is composed and checked here before any runs (the sweeper need not).
    checks_every_job = True

    def __init__(self, n_jobs: int = 2, max_stack: int = 128, executor: str = "local",
                 submitit: Any = None, run_ids_file: str | None = None) -> None:
        if executor not in ("local", "submitit"):
            print(f"error: hydra.launcher.executor: must be local or submitit; got {executor!r}", file=sys.stderr)
            sys.exit(2)
        self.n_jobs = max(1, int(n_jobs))
        self.max_stack = int(max_stack)
        self.executor = executor
        self.submitit = dict(submitit or {})
        self.run_ids_file = run_ids_file
        self.config: DictConfig | None = None
        self.task_function: Any = None
        self.hydra_context: Any = None

    def setup(self, *, hydra_context: Any, task_function: Any, config: DictConfig) -> None:
        self.config, self.task_function, self.hydra_context = config, task_function, hydra_context
        self.workers: Any = None
        if self.executor == "local":  # the workers' server starts now (or did, from the command line:
            # bench.sweep.pool.start_early), importing while the sweep is composed
            from bench.sweep.pool import Workers

            self.workers = Workers(self.n_jobs)
            self.workers.start_soon()

    def launch(self, job_overrides: Sequence[Sequence[str]], initial_job_idx: int) -> Sequence[JobReturn]:
        from bench.config.spec import ConfigError
        from bench.sweep.batched import SweepContext, run_batched

        setup_globals()
        assert self.config is not None and self.hydra_context is not None
        Path(str(self.config.hydra.sweep.dir)).mkdir(parents=True, exist_ok=True)
        ctx = SweepContext.of(self.hydra_context, self.config, self.task_function)
        workers, self.workers = self.workers, None  # (closed by the sweep; a next launch makes its own)
        if self.executor == "submitit":
            from bench.sweep.pool import SubmititWorkers

            options = {"folder": str(Path(str(self.config.hydra.sweep.dir)) / ".submitit"), "cluster": "slurm",
                       **{k: v for k, v in self.submitit.items() if v is not None}}
            workers = SubmititWorkers(str(options["folder"]), str(options["cluster"]), self.n_jobs,
                                      dict(options.get("params") or {}))
        try:
            results = run_batched(ctx, job_overrides, initial_job_idx, self.n_jobs, self.max_stack, workers,
                                  run_ids_file=self.run_ids_file)
        except ConfigError as exc:
            print(f"error: {exc}", file=sys.stderr)
            sys.exit(2)
        returns = []
        for idx, completed, value, cfg in results:
            i = idx - initial_job_idx
            if not completed:
                print(f"error: job {idx} ({' '.join(job_overrides[i])}) failed: {value}", file=sys.stderr)
            ret = JobReturn()
            ret.cfg = cfg
            ret.overrides = list(job_overrides[i])
            ret.status = JobStatus.COMPLETED if completed else JobStatus.FAILED
            ret.return_value = value  # a failed job's exception: the sweeper raises it
            returns.append(ret)
        return returns
