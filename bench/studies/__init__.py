"""The studies: the paper's reproduction (:mod:`bench.studies.paper`), the Qube hardware study,
the Lipschitz designs study, their reports and figures."""
