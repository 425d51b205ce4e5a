"""Benchmark systems, one file per system (named by ``_target_`` in ``conf/system/NAME.yaml``;
``bench.config.registry`` finds them). Nothing here lists them."""

from systems.base import System

__all__ = ["System"]
