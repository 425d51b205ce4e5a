"""``hydra/sweeper=kkl`` (the suite's default): every job of a sweep (the command line's sweeps
and the experiment file's ``hydra.sweeper.params``) composed by Hydra and checked before the
first one is launched, whatever the launcher. A bad value anywhere stops the sweep with one line
and exit code 2, before any row. The jobs are the combinations Hydra's basic sweeper makes
(:func:`bench.sweep.batched.expand`); a launcher that checks every job itself (``checks_every_job``, the
batched one) is handed them unchecked."""


import sys
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Optional

from hydra.core.config_store import ConfigStore
from hydra.core.plugins import Plugins
from hydra.plugins.sweeper import Sweeper
from omegaconf import DictConfig, OmegaConf


@dataclass
class KKLSweeperConf:
    _target_: str = "hydra_plugins.kkl_batched_launcher.kkl_sweeper.KKLSweeper"
    max_batch_size: Optional[int] = None  # noqa: UP045 - OmegaConf's structured configs read Optional
    params: Any = field(default_factory=dict)
    # a YAML file listing the sweep's jobs (each a list of overrides), instead of the combinations
    # of params: what a study runs as one sweep (each job combined with the command line's)
    jobs_file: Any = None


ConfigStore.instance().store(group="hydra/sweeper", name="kkl", node=KKLSweeperConf, provider="kkl-bench")


def read_jobs_file(path: str) -> list[list[str]]:
    """The jobs a ``hydra.sweeper.jobs_file`` lists: a YAML list of lists of override strings."""
    import yaml

    from bench.config.spec import ConfigError

    try:
        with open(path, encoding="utf-8") as fh:
            jobs = yaml.safe_load(fh)
    except (OSError, UnicodeDecodeError, yaml.YAMLError) as exc:
        raise ConfigError(f"hydra.sweeper.jobs_file: cannot read {path}: {' '.join(str(exc).split())}") from None
    if not (isinstance(jobs, list) and jobs and all(isinstance(j, list) and all(isinstance(o, str) for o in j)
                                                     for j in jobs)):
        raise ConfigError(f"hydra.sweeper.jobs_file: {path} must be a non-empty YAML list of lists of overrides")
    return jobs


class KKLSweeper(Sweeper):
    def __init__(self, max_batch_size: int | None = None, params: dict[str, str] | None = None,
                 jobs_file: str | None = None) -> None:
        self.max_batch_size = max_batch_size
        self.params = dict(params or {})
        self.jobs_file = jobs_file
        self.config: DictConfig | None = None
        self.hydra_context: Any = None
        self.launcher: Any = None

    def setup(self, *, hydra_context: Any, task_function: Any, config: DictConfig) -> None:
        self.config, self.hydra_context = config, hydra_context
        self.launcher = Plugins.instance().instantiate_launcher(
            hydra_context=hydra_context, task_function=task_function, config=config)

    def sweep(self, arguments: list[str]) -> Any:
        from hydra.errors import HydraException

        from bench.config.spec import ConfigError
        from bench.sweep.batched import expand

        assert self.config is not None
        try:
            if self.jobs_file is not None:
                # the command line's value of a key replaces a listed job's: listed jobs that
                # then coincide run once
                parsed: dict[str, Any] = {}
                combined = (job for listed in read_jobs_file(str(self.jobs_file))
                            for job in expand([*listed, *arguments], parsed))
                jobs = list({tuple(job): job for job in combined}.values())
            else:
                jobs = expand([*(f"{k}={v}" for k, v in self.params.items()), *arguments])
        except (HydraException, ConfigError) as exc:
            print(f"error: {' '.join(str(exc).split())}", file=sys.stderr)
            sys.exit(2)
        if not getattr(self.launcher, "checks_every_job", False):
            self._check(jobs)
        sweep_dir = Path(str(self.config.hydra.sweep.dir))
        sweep_dir.mkdir(parents=True, exist_ok=True)
        OmegaConf.save(self.config, sweep_dir / "multirun.yaml")
        size = self.max_batch_size or len(jobs) or 1
        returns = []
        for start in range(0, len(jobs), size):
            results = self.launcher.launch(jobs[start:start + size], initial_job_idx=start)
            for r in results:
                _ = r.return_value  # a failed job's exception is raised here, as Hydra's sweepers do
            returns.append(results)
        return returns

    def _check(self, jobs: list[list[str]]) -> None:
        """Compose and check every job in this process; a bad input exits here (one line, code 2)."""
        from hydra.errors import HydraException
        from omegaconf.errors import OmegaConfBaseException

        from bench.config.spec import ConfigError, hydra_error_line
        from bench.sweep.batched import SweepContext, compose_job, job_label, spec_of

        ctx = SweepContext(self.hydra_context, self.config, "", "", None)
        for idx, job in enumerate(jobs):
            try:
                spec_of(compose_job(ctx, job, idx))
            except (HydraException, OmegaConfBaseException) as exc:
                print(f"error: {hydra_error_line(exc)}", file=sys.stderr)
                sys.exit(2)
            except ConfigError as exc:
                print(f"error: {exc} ({job_label(idx, jobs)})", file=sys.stderr)
                sys.exit(2)
