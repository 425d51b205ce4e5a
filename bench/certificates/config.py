"""The ``lipschitz.*`` config keys, apart from the certificate code (:mod:`bench.certificates.lipsdp`):
a run's config imports only this record, so that editing the certificates changes no
training's identity (``bench.config.identity.training_id`` hashes what the config imports)."""

from __future__ import annotations

from dataclasses import dataclass

from bench.records import Record, at_least, positive, setting


@dataclass(frozen=True)
class LipschitzConfig(Record):
    """The ``lipschitz.*`` keys: which certificates a trained network gets."""

    exact: bool = setting(True, doc="compute lip_exact (the exact constant by linear regions) where it fits")
    exact_max_neurons: int = at_least(1, 32, "lip_exact only for networks of at most this many hidden neurons")
    exact_time_limit: float = positive(30.0, "seconds per network before lip_exact gives up (left empty)")
