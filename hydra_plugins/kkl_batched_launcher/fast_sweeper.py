"""``hydra/sweeper=kkl`` (the suite's default): Hydra's basic sweeper that composes and checks
every job of the sweep (the command line's sweeps and the experiment file's
``hydra.sweeper.params``, any number of them) before the first one is launched, whatever the
launcher. A bad value anywhere stops the sweep with one line and exit code 2, before any row.

Hydra's own check (``validate_batch_is_legal``) composes each job from scratch (about 0.2 s a
job) and checks only that it composes; this one shares one composition per choice of config
groups (:func:`compose_jobs`) and checks every job's records (``bench.config.resolve``)."""

import copy
import re
import sys
import warnings
from collections.abc import Iterator
from dataclasses import dataclass, field
from typing import Any

from hydra._internal.core_plugins.basic_sweeper import BasicSweeper
from hydra.core.config_store import ConfigStore
from omegaconf import OmegaConf


@dataclass
class FastSweeperConf:
    _target_: str = "hydra_plugins.kkl_batched_launcher.fast_sweeper.FastSweeper"
    max_batch_size: Any = None
    params: Any = field(default_factory=dict)


ConfigStore.instance().store(group="hydra/sweeper", name="kkl", node=FastSweeperConf, provider="kkl-bench")



def job_run_configs(config_loader: Any, master: Any, jobs: list[list[str]]) -> Iterator[dict[str, Any]]:
    """Each job's run config (without Hydra's node) as plain resolved values: one Hydra
    composition per choice of config groups, then each job's values set into a copy of that
    composition's plain dict (a few hundred microseconds a job, where copying the composed
    config with its Hydra node costs about 10 ms). Deletions (``~key``) are honoured."""
    from hydra.core.override_parser.types import OverrideType

    from bench.sweep import sweep_base
    from hydra_plugins.kkl_batched_launcher.batched_launcher import split_jobs

    bases: dict[tuple[str, ...], dict[str, Any]] = {}
    for groups, values in split_jobs(config_loader, jobs):
        if groups not in bases:
            # the composition the launcher's job configs are copied from (left as it is)
            bases[groups] = OmegaConf.to_container(sweep_base(config_loader, master, groups), resolve=False)
            bases[groups].pop("hydra", None)
        d = copy.deepcopy(bases[groups])
        for o in values:
            if o.key_or_group.startswith("hydra"):
                continue
            *parents, leaf = o.key_or_group.split(".")
            node = d
            for p in parents:
                node = node.setdefault(p, {}) if isinstance(node, dict) else {}
            if not isinstance(node, dict):
                continue
            if o.type == OverrideType.DEL:
                node.pop(leaf, None)
            else:
                node[leaf] = o.value()
        yield _resolved(d)


_SIMPLE_INTERPOLATION = re.compile(r"^\$\{([A-Za-z_][\w.]*)\}$")


def _resolved(d: dict[str, Any]) -> dict[str, Any]:
    """``d`` with its interpolations resolved: plain ``${key.path}`` references directly, any
    other kind (resolvers, string templates) by OmegaConf."""
    fallback = False

    def lookup(path: str, depth: int = 0) -> Any:
        node: Any = d
        for part in path.split("."):
            node = node[part]
        return value(node, depth + 1)

    def value(v: Any, depth: int = 0) -> Any:
        nonlocal fallback
        if isinstance(v, str) and "${" in v:
            m = _SIMPLE_INTERPOLATION.match(v)
            if m is None or depth > 16:
                fallback = True
                return v
            try:
                return lookup(m.group(1), depth)
            except (KeyError, TypeError):
                fallback = True
                return v
        if isinstance(v, dict):
            return {k: value(x, depth) for k, x in v.items()}
        if isinstance(v, list):
            return [value(x, depth) for x in v]
        return v

    out = value(d)
    return OmegaConf.to_container(OmegaConf.create(d), resolve=True) if fallback else out


class FastSweeper(BasicSweeper):
    def sweep(self, arguments: list[str]) -> Any:
        from bench.stages import stage
        from bench.sweep import current_session

        # A session's sweep is checked once, while it is planned (the same command line again)
        sweep_dir = str(self.config.hydra.sweep.dir)
        session = current_session()
        if session is None or (sweep_dir, tuple(arguments)) not in session.checked:
            with stage("sweep check"):
                specs = self._check_all(arguments)
            checked = {(sweep_dir, tuple(job)): spec for job, spec in specs}
            if session is not None and session.planning:  # the launcher plans with these
                session.checked.add((sweep_dir, tuple(arguments)))
                session.specs.update(checked)
            elif isinstance(getattr(self.launcher, "checked", None), dict):  # the batched launcher's
                self.launcher.checked.update(checked)
        return super().sweep(arguments)

    def _check_all(self, arguments: list[str]) -> list[tuple[list[str], Any]]:
        """Every job's overrides with its checked spec (``bench.config.RunSpec``); a bad input
        exits here (one line, code 2)."""
        from hydra.core.override_parser.overrides_parser import OverridesParser
        from hydra.errors import HydraException
        from omegaconf.errors import OmegaConfBaseException

        from bench.config import ConfigError, resolve
        from bench.run import hydra_error_line

        params = [*self._parse_config(), *arguments]
        try:
            parser = OverridesParser.create(config_loader=self.hydra_context.config_loader)
            batches = self.split_arguments(parser.parse_overrides(params), None)
        except HydraException as exc:
            print(f"error: {' '.join(str(exc).split())}", file=sys.stderr)
            sys.exit(2)
        jobs = [job for batch in batches for job in batch]
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            try:
                return [(job, resolve(cfg)) for job, cfg in
                        zip(jobs, job_run_configs(self.hydra_context.config_loader, self.config, jobs))]
            except (HydraException, OmegaConfBaseException) as exc:
                print(f"error: {hydra_error_line(exc)}", file=sys.stderr)
                sys.exit(2)
            except ConfigError as exc:
                print(f"error: {exc}", file=sys.stderr)
                sys.exit(2)

    def validate_batch_is_legal(self, batch: Any) -> None:
        return None  # every job was composed and checked before the first batch
