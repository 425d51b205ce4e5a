"""``python -m bench.run -m hydra/launcher=batched ...``: batched training for a sweep.

The launcher composes every job's config, trains all networks that are not cached yet as stacks
(:func:`bench.sweep.prefit`, one loop per architecture, the stacks spread over ``n_jobs``
processes), then hands the jobs to Hydra's joblib launcher; each job loads its network from the
fit cache and only evaluates, certifies and writes its row.
"""


from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

from hydra.core.config_store import ConfigStore
from hydra.core.utils import JobReturn
from hydra_plugins.hydra_joblib_launcher.config import JobLibLauncherConf
from hydra_plugins.hydra_joblib_launcher.joblib_launcher import JoblibLauncher


@dataclass
class BatchedLauncherConf(JobLibLauncherConf):
    _target_: str = "hydra_plugins.kkl_batched_launcher.batched_launcher.BatchedLauncher"
    n_jobs: int = 2
    max_stack: int = 128  # networks per stack


ConfigStore.instance().store(group="hydra/launcher", name="batched", node=BatchedLauncherConf,
                             provider="kkl-bench")


class BatchedLauncher(JoblibLauncher):
    def __init__(self, max_stack: int = 128, **kwargs: Any) -> None:
        super().__init__(**kwargs)
        self.max_stack = int(max_stack)

    def launch(self, job_overrides: Sequence[Sequence[str]], initial_job_idx: int) -> Sequence[JobReturn]:  # noqa: E501
        from bench.sweep import prefit, specs_of_sweep

        assert self.config is not None and self.hydra_context is not None
        specs = specs_of_sweep(self.hydra_context.config_loader, self.config, job_overrides)
        n_jobs = int(self.joblib.get("n_jobs") or 1)
        prefit(specs, n_jobs=n_jobs if n_jobs > 0 else 2, max_stack=self.max_stack)
        return super().launch(job_overrides, initial_job_idx)
