"""Worker processes for a batched sweep: safe to start from any process, and never outliving it.

The workers are forked by multiprocessing's *forkserver*: a fresh single-threaded server process,
started once, that imports the modules a sweep's tasks use (:data:`PRELOAD`) and forks each
worker from itself. The launcher's own process may have threads (BLAS pools, a progress bar's
monitor, a user's plugin); the server has none, because the first module it imports
(:mod:`bench.sweep.one_thread`) limits every BLAS and OpenMP pool to one thread (the workers
are the parallelism), so no fork ever copies a process with other threads alive. With
``KKL_FORK_LOG=PATH`` set, every fork in the server appends its thread count to PATH (what the
tests check).

Each worker watches its parent (``multiprocessing.parent_process()``): when the launcher dies,
even by ``kill -9``, the worker kills itself at once, so no worker appends a row after its
launcher is gone. A launcher started by a study (or the leaderboard) watches the study the same
way (:func:`die_with_study`: ``$KKL_PARENT`` names it), so killing the study stops the whole
sweep. A worker that dies under the launcher (the out-of-memory killer) breaks the pool: the
launcher starts new workers (:meth:`Workers.restart`) and goes on. Tasks and their arguments are pickled; where forkserver is not available
(not POSIX) the tasks run one after another in this process, with the same results.
"""

from __future__ import annotations

import multiprocessing as mp
import os
import signal
import threading
from collections.abc import Callable, Sequence
from concurrent.futures import Future, ProcessPoolExecutor
from concurrent.futures.process import BrokenProcessPool
from typing import Any

# What the server imports before it forks a worker: the workers start with them imported.
PRELOAD = ["bench.sweep.preload"]

# What the server imports first, before any preload: one thread per BLAS / OpenMP pool.
ONE_THREAD_MODULE = "bench.sweep.one_thread"


def can_fork() -> bool:
    """Whether worker processes can be made (a forkserver: POSIX)."""
    return "forkserver" in mp.get_all_start_methods()


def thread_count() -> int:
    """The number of OS threads of this process (native ones too: BLAS pools, OpenMP)."""
    try:
        return len(os.listdir("/proc/self/task"))
    except OSError:
        return threading.active_count()


def log_fork() -> None:
    """Before a fork: append this process's thread count to ``$KKL_FORK_LOG`` (if set)."""
    path = os.environ.get("KKL_FORK_LOG")
    if path:
        with open(path, "a") as fh:
            fh.write(f"{os.getpid()} {thread_count()}\n")


def _context(preload: list[str]) -> Any:
    """The forkserver context; its server (one per process, started by the first pool) imports
    :data:`ONE_THREAD_MODULE`, then ``preload``, before it forks a worker."""
    ctx = mp.get_context("forkserver")
    ctx.set_forkserver_preload([ONE_THREAD_MODULE, *preload])
    return ctx


def _die_with_parent() -> None:
    """In a worker: wait for the parent's end, then end this process (SIGKILL: nothing runs after)."""
    from multiprocessing.connection import wait

    parent = mp.parent_process()
    if parent is None:
        return
    wait([parent.sentinel])
    os.kill(os.getpid(), signal.SIGKILL)


def _init_worker() -> None:
    """A worker's start: one BLAS and torch thread, and a watchdog on the launcher."""
    import sys

    from threadpoolctl import threadpool_limits

    threadpool_limits(1)
    torch = sys.modules.get("torch")
    if torch is not None:
        torch.set_num_threads(1)
    threading.Thread(target=_die_with_parent, name="parent-watchdog", daemon=True).start()


PARENT_ENV = "KKL_PARENT"  # a study's pid: its launcher ends when that process ends


def die_with_study() -> None:
    """In a launcher a study started (``$KKL_PARENT`` = the study's pid, its parent): a thread
    that ends this process (SIGKILL; its workers and server follow, as they watch it) once the
    study is gone, killed or not, so that no part of the sweep outlives it. Nothing without the
    variable: a sweep started from a shell goes on after the shell (``nohup``)."""
    value = os.environ.get(PARENT_ENV, "")
    if not value.isdigit() or int(value) != os.getppid():
        return  # not started by that study (or it is gone already: then getppid differs too)
    study = int(value)

    def watch() -> None:
        import time

        while os.getppid() == study:
            time.sleep(0.2)
        os.kill(os.getpid(), signal.SIGKILL)

    threading.Thread(target=watch, name="study-watchdog", daemon=True).start()


def study_env() -> dict[str, str]:
    """The environment a study gives the launcher it starts (:func:`die_with_study`)."""
    return {**os.environ, PARENT_ENV: str(os.getpid())}


class Workers:
    """``n_jobs`` worker processes, started at the first :meth:`submit` and reused until
    :meth:`close`. With ``n_jobs = 1`` (or no forkserver) tasks run at submit time in this
    process. ``preload``: the modules the server imports (default :data:`PRELOAD`, a sweep's;
    a process's first pool decides, since its server is started once)."""

    def __init__(self, n_jobs: int, preload: list[str] | None = None) -> None:
        self.n_jobs = max(1, int(n_jobs)) if can_fork() else 1
        self.preload = PRELOAD if preload is None else preload
        self._executor: ProcessPoolExecutor | None = None
        self._starting: threading.Thread | None = None

    def __enter__(self) -> Workers:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def start(self) -> None:
        """Start the workers now (the server imports :data:`PRELOAD` meanwhile, on another core)."""
        if self.n_jobs > 1 and self._executor is None:
            self._executor = ProcessPoolExecutor(self.n_jobs, mp_context=_context(self.preload),
                                                 initializer=_init_worker)
            self._executor.submit(int).result()  # the server and the workers exist from here

    def start_soon(self) -> None:
        """:meth:`start` in a thread: this process goes on while the server imports (the
        launcher itself never forks: its threads are safe)."""
        if self.n_jobs > 1 and self._executor is None and self._starting is None:
            self._starting = threading.Thread(target=self.start, name="workers-start", daemon=True)
            self._starting.start()

    def ready(self) -> bool:
        """Whether a :meth:`submit` now would not wait for the workers to start."""
        return self.n_jobs == 1 or (self._executor is not None
                                    and (self._starting is None or not self._starting.is_alive()))

    def submit(self, fn: Callable[..., Any], *args: Any) -> Future:
        if self._starting is not None:
            self._starting.join()
            self._starting = None
        if self.n_jobs == 1:
            done: Future = Future()
            try:
                done.set_result(fn(*args))
            except BaseException as exc:  # noqa: BLE001 - delivered by result(), as a worker's would be
                done.set_exception(exc)
            return done
        self.start()
        assert self._executor is not None
        try:
            return self._executor.submit(fn, *args)
        except BrokenProcessPool:  # a worker died since the last task: new workers, then the task
            self.restart()
            self.start()
            return self._executor.submit(fn, *args)

    def map(self, fn: Callable[..., Any], calls: Sequence[tuple]) -> list[Any]:
        """``[fn(*args) for args in calls]``, in the workers; results in the calls' order."""
        futures = [self.submit(fn, *args) for args in calls]
        return [f.result() for f in futures]

    def restart(self) -> None:
        """New workers after a worker died (the pool is broken: every pending task of it fails
        with ``BrokenProcessPool``); the next :meth:`submit` starts them."""
        if self._executor is not None:
            self._executor.shutdown(wait=False, cancel_futures=True)
            self._executor = None

    def close(self) -> None:
        if self._starting is not None:
            self._starting.join()
            self._starting = None
        if self._executor is not None:
            self._executor.shutdown(wait=True, cancel_futures=True)
            self._executor = None


def start_early(argv: Sequence[str]) -> None:
    """Start the workers' server from a batched sweep's command line, before the launcher's
    process has imported and composed anything: the server imports :data:`PRELOAD` on the other
    core meanwhile, and the launcher's :class:`Workers` are forked from it (one server per
    process). Only for a command line that names the batched launcher with local workers (``-m
    hydra/launcher=batched``, more than one process); anything else starts nothing. A command
    that ends first (a bad input, ``--help``) leaves nothing behind: the server ends with it."""
    args = list(argv)
    if not ({"-m", "--multirun"} & set(args)) or "hydra/launcher=batched" not in args or not can_fork():
        return
    values = dict(a.split("=", 1) for a in args if a.startswith("hydra.launcher.") and "=" in a)
    if values.get("hydra.launcher.executor", "local") != "local" or values.get("hydra.launcher.n_jobs") in ("0", "1"):
        return
    threading.Thread(target=_start_server, name="server-start", daemon=True).start()


def _start_server() -> None:
    """Start the forkserver of :data:`PRELOAD` (if it is not running) by making one process that
    does nothing: the server is started, imports its preload and forks that process."""
    process = _context(PRELOAD).Process(target=int, daemon=True)
    process.start()
    process.join()


class SubmititWorkers:
    """The same interface as :class:`Workers` on a submitit executor: every task a submitit job
    (SLURM with ``cluster="slurm"``, or submitit's local executor, the same code path, with
    ``cluster="local"``). ``params`` go to ``update_parameters`` (e.g. ``timeout_min``,
    ``slurm_partition``). Each job's result is delivered through a :class:`Future`."""

    def __init__(self, folder: str, cluster: str = "local", n_jobs: int = 2, params: dict | None = None) -> None:
        import submitit

        self.n_jobs = max(1, int(n_jobs))
        self._executor = submitit.AutoExecutor(folder=folder, cluster=cluster)
        self._executor.update_parameters(**(params or {}))
        self._waiters: list[threading.Thread] = []

    def __enter__(self) -> SubmititWorkers:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def start_soon(self) -> None:
        """Nothing to start: each task is its own job."""

    def ready(self) -> bool:
        return True

    def submit(self, fn: Callable[..., Any], *args: Any) -> Future:
        job = self._executor.submit(fn, *args)
        done: Future = Future()

        def wait_for_job() -> None:
            try:
                done.set_result(job.result())
            except BaseException as exc:  # noqa: BLE001 - delivered by result()
                done.set_exception(exc)

        waiter = threading.Thread(target=wait_for_job, name="submitit-job", daemon=True)
        waiter.start()
        self._waiters.append(waiter)
        return done

    def map(self, fn: Callable[..., Any], calls: Sequence[tuple]) -> list[Any]:
        futures = [self.submit(fn, *args) for args in calls]
        return [f.result() for f in futures]

    def close(self) -> None:
        for waiter in self._waiters:
            waiter.join()
        self._waiters.clear()
