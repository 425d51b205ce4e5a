"""The first module the sweep workers' server imports (:mod:`bench.sweep.pool`): every BLAS and
OpenMP pool of the server, and so of every worker it forks, is limited to one thread before any
numeric library loads (the workers are the parallelism; a pool's threads would be alive at each
fork otherwise). Set in the server's own environment, never in the launcher's."""

import os

ONE_THREAD = {k: "1" for k in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS",
                               "NUMEXPR_NUM_THREADS", "VECLIB_MAXIMUM_THREADS")}

os.environ.update(ONE_THREAD)
