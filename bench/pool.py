"""Worker processes for a batched sweep, forked from the launcher's process.

A sweep's parallel work (the simulations, the training stacks, the certificates, the jobs) runs
in ``n_jobs`` processes made by ``fork``: they start in milliseconds with everything the
launcher has imported and composed (torch, the job configs, Hydra's state), where spawned
workers (joblib's loky) each pay a fresh interpreter and its imports, about 2.5 s before the
first task on this project's machine. What a task needs that is not plain data (the Hydra
context, the job configs) is put in :data:`SHARED` before the first task is submitted: the
workers inherit it and nothing of it is pickled; a task's arguments and return value are pickled
as usual. Tasks run as workers free up (a short task does not wait for a long one's partner).

Each worker uses one BLAS and one torch thread (the workers are the parallelism). That is also
what makes forking safe: a worker sets its single thread before its first kernel, so it never
enters an OpenMP parallel region the launcher's process may have started (the launcher itself
only composes and schedules; a test suite's process may have trained before), and BLAS libraries
reset their thread pools at fork. Where ``fork`` is not available (not Linux) the tasks run one
after another in this process, with the same results.
"""

from __future__ import annotations

import multiprocessing as mp
import sys
from collections.abc import Callable, Sequence
from concurrent.futures import Future, ProcessPoolExecutor
from typing import Any

# State the workers inherit at fork (set before the first submit; never pickled).
SHARED: dict[str, Any] = {}


def can_fork() -> bool:
    """Whether workers can be forked (Linux; elsewhere fork is unsafe or absent)."""
    return sys.platform.startswith("linux") and "fork" in mp.get_all_start_methods()


def _one_thread() -> None:
    """A worker's BLAS and torch use one thread each (the workers are the parallelism: more
    threads only contend, as joblib's workers limit them too). torch is limited if the parent
    had imported it (a sweep's launcher always has; drawing figures does not need it)."""
    from threadpoolctl import threadpool_limits

    threadpool_limits(1)
    torch = sys.modules.get("torch")
    if torch is not None:
        torch.set_num_threads(1)


class Workers:
    """``n_jobs`` forked worker processes, made at the first :meth:`submit` (all at once: each
    sees the launcher's state as it is then) and reused until :meth:`close`. With ``n_jobs = 1``
    or no fork, tasks run at submit time in this process."""

    def __init__(self, n_jobs: int) -> None:
        self.n_jobs = max(1, int(n_jobs)) if can_fork() else 1
        self._executor: ProcessPoolExecutor | None = None

    def __enter__(self) -> Workers:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def submit(self, fn: Callable[..., Any], *args: Any) -> Future:
        if self.n_jobs == 1:
            done: Future = Future()
            try:
                done.set_result(fn(*args))
            except BaseException as exc:  # noqa: BLE001 - delivered by result(), as a worker's would be
                done.set_exception(exc)
            return done
        if self._executor is None:
            self._executor = ProcessPoolExecutor(self.n_jobs, mp_context=mp.get_context("fork"),
                                                 initializer=_one_thread)
        return self._executor.submit(fn, *args)

    def map(self, fn: Callable[..., Any], calls: Sequence[tuple]) -> list[Any]:
        """``[fn(*args) for args in calls]``, in the workers; results in the calls' order."""
        futures = [self.submit(fn, *args) for args in calls]
        return [f.result() for f in futures]

    def close(self) -> None:
        if self._executor is not None:
            self._executor.shutdown(wait=True)
            self._executor = None
