"""``python -m bench.run -m hydra/launcher=batched ...``: batched training for a sweep.

The launcher composes every job's config once, trains all networks that are not cached yet as
stacks (:func:`bench.sweep.prefit`: one loop per architecture, the stacks spread over ``n_jobs``
processes), then runs the jobs in ``n_jobs`` worker processes (joblib's loky), each a share of the jobs run as Hydra's basic launcher would run them (``run_job``: the run directory with its
``.hydra`` files, the task, the row). Each job loads its network from the fit cache and only
evaluates, certifies and writes its row.
"""

import sys
from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from hydra.core.config_store import ConfigStore
from hydra.core.override_parser.overrides_parser import OverridesParser
from hydra.core.override_parser.types import OverrideType
from hydra.core.singleton import Singleton
from hydra.core.utils import JobReturn, JobStatus, run_job, setup_globals
from hydra.plugins.launcher import Launcher
from omegaconf import DictConfig, OmegaConf, open_dict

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


def split_jobs(config_loader: Any, job_overrides: Sequence[Sequence[str]]) -> Iterator[tuple[tuple[str, ...], list]]:
    """Each job's overrides, parsed once per distinct override (parsing costs ~0.6 ms an
    override), split into its config-group choices (as written) and its value overrides."""
    parser = OverridesParser.create(config_loader=config_loader)
    parsed_lines: dict[str, Any] = {}
    for overrides in job_overrides:
        for line in overrides:
            if line not in parsed_lines:
                parsed_lines[line] = parser.parse_overrides([line])[0]
        parsed = [parsed_lines[line] for line in overrides]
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
    split = split_jobs(config_loader, job_overrides)
    for idx, (overrides, (groups, values)) in enumerate(zip(job_overrides, split), start=start):
        if any(o.type == OverrideType.DEL for o in values):
            cfg = config_loader.load_sweep_config(master, list(overrides))
        else:
            if groups not in bases:
                bases[groups] = config_loader.load_sweep_config(master, list(groups))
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
        configs.append(cfg)
    return configs


class JobFailed(RuntimeError):
    """A job's exception, carried back from a worker process with its own type and message."""


def _run_share(share: list[tuple[int, DictConfig]], hydra_context: Any, task_function: Any,
               singleton_state: dict[Any, Any]) -> list[tuple[int, bool, Any]]:
    """Run a share of the jobs in one worker process, as Hydra's launchers run a job; returns
    (index, completed, the task's return value or the job's exception)."""
    setup_globals()
    Singleton.set_state(singleton_state)
    out = []
    for i, cfg in share:
        with stage("hydra"):
            ret = run_job(hydra_context=hydra_context, task_function=task_function, config=cfg,
                          job_dir_key="hydra.sweep.dir", job_subdir_key="hydra.sweep.subdir")
        if ret.status == JobStatus.COMPLETED:
            out.append((i, True, ret._return_value))
        else:
            exc = ret._return_value
            out.append((i, False, JobFailed(f"{type(exc).__name__}: {exc}")))
    return out


class BatchedLauncher(Launcher):
    def __init__(self, n_jobs: int = 2, max_stack: int = 128) -> None:
        self.n_jobs = max(1, int(n_jobs))
        self.max_stack = int(max_stack)
        self.config: DictConfig | None = None
        self.task_function: Any = None
        self.hydra_context: Any = None
        self.job_configs: list[DictConfig] = []

    def setup(self, *, hydra_context: Any, task_function: Any, config: DictConfig) -> None:
        self.config, self.task_function, self.hydra_context = config, task_function, hydra_context

    def launch(self, job_overrides: Sequence[Sequence[str]], initial_job_idx: int) -> Sequence[JobReturn]:  # noqa: E501
        from bench.sweep import prefit, spec_of

        setup_globals()
        assert self.config is not None and self.hydra_context is not None
        Path(str(self.config.hydra.sweep.dir)).mkdir(parents=True, exist_ok=True)
        from bench.config import ConfigError
        with stage("compose"):
            self.job_configs = compose_jobs(self.hydra_context.config_loader, self.config, job_overrides,
                                            initial_job_idx)
        try:
            specs = [spec_of(c) for c in self.job_configs]
        except ConfigError as exc:
            print(f"error: {exc}", file=sys.stderr)
            sys.exit(2)
        prefit(specs, n_jobs=self.n_jobs, max_stack=self.max_stack)
        jobs = list(enumerate(self.job_configs))
        shares = [s for s in (jobs[k::self.n_jobs] for k in range(self.n_jobs)) if s]
        state = Singleton.get_state()
        if len(shares) > 1:  # loky worker processes (cloudpickle), as Hydra's joblib launcher
            from joblib import Parallel, delayed

            parts = Parallel(n_jobs=len(shares), backend="loky")(
                delayed(_run_share)(share, self.hydra_context, self.task_function, state)
                for share in shares)
            results = [r for part in parts for r in part]
        else:
            results = _run_share(shares[0], self.hydra_context, self.task_function, state) if shares else []
        returns = []
        for i, completed, value in sorted(results, key=lambda r: r[0]):
            ret = JobReturn()
            ret.cfg = self.job_configs[i]
            ret.overrides = list(job_overrides[i])
            ret.status = JobStatus.COMPLETED if completed else JobStatus.FAILED
            ret.return_value = value  # a failed job's exception: Hydra raises it with its message
            if not completed:
                print(f"error: job {i} ({' '.join(ret.overrides)}) failed: {value}", file=sys.stderr)
            returns.append(ret)
        return returns
