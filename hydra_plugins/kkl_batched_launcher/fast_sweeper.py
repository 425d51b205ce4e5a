"""``hydra/sweeper=kkl`` (the suite's default): Hydra's basic sweeper that composes and checks
every job of the sweep (the command line's sweeps and the experiment file's
``hydra.sweeper.params``, any number of them) before the first one is launched, whatever the
launcher. A bad value anywhere stops the sweep with one line and exit code 2, before any row.

Hydra's own check (``validate_batch_is_legal``) composes each job from scratch (about 0.2 s a
job) and checks only that it composes; this one shares one composition per choice of config
groups (:func:`compose_jobs`) and checks every job's records (``bench.config.resolve``)."""

import sys
import warnings
from dataclasses import dataclass, field
from typing import Any

from hydra._internal.core_plugins.basic_sweeper import BasicSweeper
from hydra.core.config_store import ConfigStore


@dataclass
class FastSweeperConf:
    _target_: str = "hydra_plugins.kkl_batched_launcher.fast_sweeper.FastSweeper"
    max_batch_size: Any = None
    params: Any = field(default_factory=dict)


ConfigStore.instance().store(group="hydra/sweeper", name="kkl", node=FastSweeperConf, provider="kkl-bench")

# The configs this process composed and checked, by their job overrides (the batched launcher
# reuses them instead of composing again).
CHECKED: dict[tuple[str, ...], Any] = {}


class FastSweeper(BasicSweeper):
    def sweep(self, arguments: list[str]) -> Any:
        self._check_all(arguments)
        return super().sweep(arguments)

    def _check_all(self, arguments: list[str]) -> None:
        from hydra.core.override_parser.overrides_parser import OverridesParser
        from hydra.errors import HydraException
        from omegaconf.errors import OmegaConfBaseException

        from bench.config import ConfigError, resolve
        from bench.run import hydra_error_line
        from hydra_plugins.kkl_batched_launcher.batched_launcher import compose_jobs

        params = [*self._parse_config(), *arguments]
        try:
            parser = OverridesParser.create(config_loader=self.hydra_context.config_loader)
            batches = self.split_arguments(parser.parse_overrides(params), None)
        except HydraException as exc:
            print(f"error: {' '.join(str(exc).split())}", file=sys.stderr)
            sys.exit(2)
        jobs = [job for batch in batches for job in batch]
        CHECKED.clear()
        try:
            configs = compose_jobs(self.hydra_context.config_loader, self.config, jobs, 0)
        except (HydraException, OmegaConfBaseException) as exc:
            print(f"error: {hydra_error_line(exc)}", file=sys.stderr)
            sys.exit(2)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            for job, cfg in zip(jobs, configs):
                try:
                    resolve(cfg)
                except ConfigError as exc:
                    print(f"error: {exc}", file=sys.stderr)
                    sys.exit(2)
                CHECKED[tuple(job)] = cfg

    def validate_batch_is_legal(self, batch: Any) -> None:
        return None  # every job was composed and checked before the first batch
