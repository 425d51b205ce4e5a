"""What the sweep workers' server imports once, before it forks them (:mod:`bench.pool`): torch
and the modules the stacks, the certificates and the jobs run, so that no worker imports them
again. It also makes one optimizer, whose first construction imports what torch.optim loads on
first use, and registers the fork log of :func:`bench.pool.log_fork`."""

import os

import cvxpy  # noqa: F401 - LipSDP's (bench.lipschitz)
import torch
from scipy.signal import lfilter  # noqa: F401 - the KKL filter's (bench.kkl)

import bench.pipeline  # noqa: F401
import bench.train  # noqa: F401
from bench.pool import log_fork

torch.optim.Adam([torch.zeros(1, requires_grad=True)], lr=1e-3)
os.register_at_fork(before=log_fork)
