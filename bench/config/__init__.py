"""The configuration stage: the records of every config group, a run's checked spec
(:mod:`bench.config.spec`), where systems and methods come from (:mod:`bench.config.registry`),
the structured-config schema Hydra validates against (:mod:`bench.config.schema`, registered
here), a run's identity (:mod:`bench.config.identity`) and the generated reference
(:mod:`bench.config.reference`)."""

from bench.config import schema  # noqa: F401 - registers the structured-config schema with Hydra
