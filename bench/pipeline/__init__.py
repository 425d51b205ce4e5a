"""One run, from its checked spec to its row: its data (:mod:`bench.pipeline.data`), the fit
(cached: :mod:`bench.pipeline.fitcache`), the estimates and metrics (:mod:`bench.pipeline.metrics`),
the certificates and the row (:mod:`bench.pipeline.execute`); and a trained observer applied to a
recording (:mod:`bench.pipeline.estimate`)."""
