"""``hydra/sweeper=kkl`` (the suite's default): Hydra's basic sweeper without its second
composition of every job before launching (``validate_batch_is_legal``). bench.run already
checks every combination of the command line before the sweep starts, and each job is composed
and checked when it runs, so the extra pass only doubled the cost of a large sweep."""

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


class FastSweeper(BasicSweeper):
    def validate_batch_is_legal(self, batch: Any) -> None:
        return None
