"""A sweep's job configs, each equal to the one Hydra's ``ConfigLoader.load_sweep_config``
composes, at the cost of one composition per distinct *group selection*.

Hydra composes every job from scratch: it reads the config files, builds the defaults tree and
merges it, then applies the job's value overrides (``gamma=10``, ``method.q=1e-4``). The tree
depends on the group choices only (``system=vanderpol``, ``+experiment=fig2``): a value
override cannot change it (the defaults list interpolates group choices only). So a job's
config is its group selection's config, composed once by ``load_sweep_config``, with the
job's value overrides applied as Hydra applies them (``OmegaConf.update``, in struct mode;
``+``, ``++`` and ``~`` as Hydra treats them) and the per-job Hydra fields set as Hydra sets
them (``hydra.overrides.task``, ``hydra.job.override_dirname``, the resolver cache;
``hydra.runtime.choices`` stay the group selection's, as no value override here touches
``hydra.*``). A key is a group choice exactly when Hydra's ``get_group_options`` knows it and
its value is not a dict, as Hydra's defaults list decides. Anything else (a package
override, a ``hydra.*`` key, an override that fails) is composed in full by Hydra, so its
errors are Hydra's own. Equal configs, the whole tree with its flags and types, are tested
job by job against ``load_sweep_config`` for every study.
"""

from __future__ import annotations

import pickle
import re
from collections.abc import Sequence
from typing import Any

import cloudpickle
from omegaconf import DictConfig, OmegaConf, open_dict


class Composer:
    """Job configs for one sweep (its ``master`` config and Hydra's config loader)."""

    def __init__(self, config_loader: Any, master: DictConfig) -> None:
        from hydra.core.override_parser.overrides_parser import OverridesParser

        self.loader, self.master = config_loader, master
        self.parser = OverridesParser.create()
        self.bases: dict[tuple[str, ...], bytes] = {}  # a group selection -> its config, pickled
        self._is_group: dict[str, bool] = {}
        self._parsed: dict[str, Any] = {}  # an override's text -> Hydra's parse of it (a sweep repeats them)
        self.full = 0  # jobs composed in full (the fallback)

    def compose(self, overrides: Sequence[str]) -> DictConfig:
        """One job's config, as ``load_sweep_config(master, overrides)`` returns it."""
        overrides = list(overrides)
        try:
            parsed = self._parse(overrides)
            split = self._split(parsed)
        except Exception:  # noqa: BLE001 - Hydra says what is wrong with it
            split = None
        if split is not None:
            try:
                return self._from_base(parsed, *split)
            except Exception:  # noqa: BLE001 - Hydra's own composition, and its own error
                pass
        self.full += 1
        return self.loader.load_sweep_config(self.master, overrides)

    def selection(self, overrides: Sequence[str]) -> tuple[str, ...] | None:
        """The group overrides a job's config is composed from (None: one composed in full)."""
        try:
            split = self._split(self._parse(list(overrides)))
        except Exception:  # noqa: BLE001 - (composed in full, by Hydra)
            return None
        return None if split is None else split[0]

    def _parse(self, overrides: list[str]) -> list[Any]:
        for o in overrides:
            if o not in self._parsed:
                self._parsed[o] = self.parser.parse_overrides([o])[0]
        return [self._parsed[o] for o in overrides]

    def _split(self, parsed: list[Any]) -> tuple[tuple[str, ...], list[Any]] | None:
        """The job's group overrides (the base's key) and its value overrides, or None for a job
        this class leaves to Hydra."""
        groups, values = [], []
        for o in parsed:
            if o.package is not None or o.is_sweep_override() or o.is_hydra_override():
                return None
            if self._group(o.key_or_group) and not isinstance(o.value(), dict):
                if o.is_force_add() or o.is_delete():
                    return None
                groups.append(o.input_line)
            else:
                values.append(o)
        return tuple(groups), values

    def _group(self, key: str) -> bool:
        if key not in self._is_group:
            self._is_group[key] = bool(self.loader.get_group_options(key, results_filter=None))
        return self._is_group[key]

    def _from_base(self, parsed: list[Any], groups: tuple[str, ...], values: list[Any]) -> DictConfig:
        if groups not in self.bases:  # kept pickled: a copy by unpickling costs half a deepcopy
            self.bases[groups] = cloudpickle.dumps(self.loader.load_sweep_config(self.master, list(groups)))
        cfg = pickle.loads(self.bases[groups])
        for o in values:
            apply_override(cfg, o)
        app = [o.input_line for o in parsed]
        with open_dict(cfg.hydra):  # (hydra.runtime.choices: the base's; no value override here touches hydra.*)
            cfg.hydra.overrides.task = app
            dirname = cfg.hydra.job.config.override_dirname
            cfg.hydra.job.override_dirname = override_dirname(parsed, list(dirname.exclude_keys),
                                                              dirname.item_sep, dirname.kv_sep)
        OmegaConf.copy_cache(from_config=self.master, to_config=cfg)
        return cfg


def apply_override(cfg: DictConfig, o: Any) -> None:
    """A value override applied as Hydra applies it (``OmegaConf.update`` in struct mode;
    ``+key=v`` only where nothing is, ``++key=v`` anywhere, ``~key`` deletes); a value Hydra
    would refuse raises (and the job is then composed by Hydra, which says why)."""
    key, value = o.key_or_group, o.value()
    if o.is_delete():
        current = OmegaConf.select(cfg, key, throw_on_missing=False)
        if current is None or (value is not None and value != current):
            raise KeyError(key)
        parent, _, leaf = key.rpartition(".")
        with open_dict(cfg):
            node = OmegaConf.select(cfg, parent) if parent else cfg
            del node[leaf]
    elif o.is_add():
        if OmegaConf.select(cfg, key, throw_on_missing=False) is not None and not isinstance(value, (dict, list)):
            raise KeyError(key)
        OmegaConf.update(cfg, key, value, merge=True, force_add=True)
    elif o.is_force_add():
        OmegaConf.update(cfg, key, value, merge=True, force_add=True)
    else:
        OmegaConf.update(cfg, key, value, merge=True)


def override_dirname(parsed: list[Any], exclude_keys: list[str], item_sep: str, kv_sep: str) -> str:
    """``hydra.job.override_dirname`` of a job's overrides, as Hydra documents it: the
    overrides not in ``exclude_keys``, sorted, joined by ``item_sep``, ``=`` written ``kv_sep``."""
    lines = sorted(o.input_line for o in parsed if o.key_or_group not in exclude_keys)
    return re.sub("=", kv_sep, item_sep.join(lines))
