"""What the sweep workers' server imports once, before it forks them (:mod:`bench.sweep.pool`): torch
and the modules the stacks, the certificates and the jobs run, so that no worker imports them
again. It also makes one optimizer, whose first construction imports what torch.optim loads on
first use, and registers the fork log of :func:`bench.sweep.pool.log_fork`."""

import os

import cvxpy  # noqa: F401 - LipSDP's (bench.certificates.lipsdp)
import torch
from scipy.signal import lfilter  # noqa: F401 - the KKL filter's (bench.data.kkl)

import bench.pipeline.execute  # noqa: F401
import bench.training.train  # noqa: F401
from bench.sweep.pool import log_fork

torch.optim.Adam([torch.zeros(1, requires_grad=True)], lr=1e-3)
os.register_at_fork(before=log_fork)
