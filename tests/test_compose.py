"""A sweep's jobs composed once per group selection (:class:`bench.sweep.compose.Composer`) are
the configs Hydra's ``load_sweep_config`` composes: the whole tree with the ``hydra`` node, each
node's type, flags and values (their Python types too), the resolver cache and the YAML."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import pytest
from omegaconf import DictConfig, ListConfig, OmegaConf

from bench.studies.registry import studies


def _same(a: Any, b: Any, where: str = "") -> None:
    assert type(a) is type(b), where
    if not isinstance(a, (DictConfig, ListConfig)):
        assert type(a) is type(b) and a == b, f"{where}: {a!r} != {b!r}"
        return
    assert OmegaConf.is_struct(a) == OmegaConf.is_struct(b), where
    assert OmegaConf.is_readonly(a) == OmegaConf.is_readonly(b), where
    assert OmegaConf.get_type(a) is OmegaConf.get_type(b), where
    keys = list(a.keys()) if isinstance(a, DictConfig) else list(range(len(a)))
    assert keys == (list(b.keys()) if isinstance(b, DictConfig) else list(range(len(b)))), where
    for k in keys:
        inter = OmegaConf.is_interpolation(a, k)
        assert inter == OmegaConf.is_interpolation(b, k), f"{where}.{k}"
        if inter or OmegaConf.is_missing(a, k):
            continue  # the raw text is compared with the container below
        _same(a[k], b[k], f"{where}.{k}")
    assert repr(OmegaConf.to_container(a, resolve=False)) == repr(OmegaConf.to_container(b, resolve=False)), where


def compare_study_jobs(name: str, tmp_path: Path, limit: int | None = None) -> int:
    """Compose every job of a study's sweeps (its command line's, as ``run_sweeps`` builds it)
    both ways and compare them; the number of jobs."""
    from hydra import initialize_config_dir
    from hydra.core.global_hydra import GlobalHydra
    from hydra.types import RunMode

    import bench.config.schema  # noqa: F401
    from bench.config.registry import CONF_DIR
    from bench.sweep.compose import Composer

    study = next(s for s in studies() if s.name == name)
    task = [f"results_dir={tmp_path}"]
    hydra_args = ["hydra/launcher=batched", f"hydra.sweep.dir={tmp_path}/multirun",
                  "hydra.sweep.subdir=${experiment}/${hydra.job.num}"]
    jobs = study.jobs(task)[:limit]
    with initialize_config_dir(config_dir=str(CONF_DIR), version_base="1.3", job_name="run"):
        loader = GlobalHydra.instance().config_loader()
        master = loader.load_configuration("config", [*hydra_args, *task], run_mode=RunMode.MULTIRUN)
        composer = Composer(loader, master)
        for job in jobs:
            fast, full = composer.compose(job), loader.load_sweep_config(master, job)
            _same(fast, full, " ".join(job))
            assert OmegaConf.to_yaml(fast) == OmegaConf.to_yaml(full)
            assert OmegaConf.get_cache(fast) == OmegaConf.get_cache(full)
        assert composer.full == 0  # every job of a study takes the cached path
        assert len(composer.bases) < len(jobs)
    return len(jobs)


def test_one_study_s_jobs_compose_as_hydra_composes_them(tmp_path: Path) -> None:
    assert compare_study_jobs("qube", tmp_path) > 10


@pytest.mark.slow
@pytest.mark.parametrize("name", [s.name for s in studies() if s.name != "qube" and s.experiments])
def test_every_job_of_every_study_composes_as_hydra_composes_it(name: str, tmp_path: Path) -> None:
    assert compare_study_jobs(name, tmp_path) > 10


def test_value_overrides_follow_hydra_and_anything_else_falls_back(tmp_path: Path) -> None:
    from hydra import initialize_config_dir
    from hydra.core.global_hydra import GlobalHydra
    from hydra.errors import HydraException
    from hydra.types import RunMode

    import bench.config.schema  # noqa: F401
    from bench.config.registry import CONF_DIR
    from bench.sweep.compose import Composer

    with initialize_config_dir(config_dir=str(CONF_DIR), version_base="1.3", job_name="run"):
        loader = GlobalHydra.instance().config_loader()
        master = loader.load_configuration("config", [f"results_dir={tmp_path}"], run_mode=RunMode.MULTIRUN)
        composer = Composer(loader, master)
        for job in (["system=vanderpol", "gamma=3", "+method.extra=1"], ["method=ekf", "++seed=4", "~seed"],
                    ["method=mlp", "method.hidden=[4,4]", "data.m=200"], ["method={hidden: [3]}", "seed=1"]):
            _same(composer.compose(job), loader.load_sweep_config(master, job), " ".join(job))
        assert composer.full == 0
        for bad in (["gamma=1", "nokey=3"], ["+seed=2"]):  # Hydra's own errors, by its own composition
            with pytest.raises(HydraException) as ours:
                composer.compose(bad)
            with pytest.raises(HydraException) as theirs:
                loader.load_sweep_config(master, bad)
            assert str(ours.value) == str(theirs.value)
        assert composer.full == 2
