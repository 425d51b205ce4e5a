"""The batched sweep, a Python API on Hydra's public interfaces: compose every job, check them
all, train the sweep's networks in stacks, certify them, then run the jobs.

A sweep's jobs are composed as Hydra composes them (``ConfigLoader.load_sweep_config``, as
Hydra's own joblib launcher does, once per group selection: :mod:`bench.sweep.compose`) and
each job's config is the one it runs and the one its ``.hydra/config.yaml`` records; all of them
are checked (``bench.config.spec.resolve``) before anything runs, so a bad value anywhere stops
the sweep with one line and exit code 2. Every network the sweep needs and
the fit cache lacks is then trained in stacks of one architecture (``methods.base.fit_together``),
each member with its own data, initialization and minibatch order, and written to the fit
cache; the jobs then only evaluate, each composed from its overrides and run by Hydra's
``run_job`` in a worker process (:mod:`bench.sweep.pool`). The launcher plugin ``hydra/launcher=batched`` is a thin adapter over
:func:`run_batched`.
"""

from __future__ import annotations

import importlib
import sys
import time
import warnings
from collections import defaultdict
from collections.abc import Iterable, Iterator, Sequence
from concurrent.futures import as_completed
from concurrent.futures.process import BrokenProcessPool
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

from omegaconf import DictConfig

from bench.config.spec import ConfigError, RunSpec, resolve
from bench.data.datasets import SIMULATED_PARTS, learn_input_gains_of, simulated_part
from bench.pipeline.data import dataset_for, inputs_of
from bench.pipeline.fitcache import fit_path, save_fit, write_atomically
from bench.store.results import TABLE_NAME, ok_run_ids
from bench.sweep.compose import Composer
from bench.sweep.pool import Workers


def spec_of(job_config: DictConfig) -> RunSpec:
    """The checked spec of one job's composed config (``resolve`` sets its ``hydra`` node aside)."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return resolve(job_config)


def _train_chunk(specs: list[RunSpec], keys: list[str], desc: str) -> list[int]:
    """Train one stack and write each member's fit to the cache; the positions of the members
    that trained (a failed member's fit records its failure, and its job says so)."""
    import torch

    from methods.base import fit_together

    torch.set_num_threads(1)
    kept = []
    for i, spec in enumerate(specs):
        try:
            kept.append((i, spec, dataset_for(spec)))
        except Exception:  # noqa: BLE001 - the job records it as its own failed row
            continue
    if not kept:
        return []
    index, specs, datasets = (list(t) for t in zip(*kept))
    observers = [s.build_observer() for s in specs]
    try:
        reports = fit_together(observers, datasets, progress=True, desc=desc)  # type: ignore[arg-type]
    except Exception:  # noqa: BLE001 - every member failed (or the stack did): each job trains
        return []      # alone and records its own failure as a row, and the sweep goes on
    for spec, i, obs, rep in zip(specs, index, observers, reports):
        save_fit(spec.cache_dir, keys[i], obs, rep)  # type: ignore[arg-type]
    return [i for i, rep in zip(index, reports) if rep.error is None]


def _certify(specs: list[RunSpec], keys: list[str], lip_T: list[bool]) -> None:
    """Certify trained networks from the fit cache into the certificate cache (once per
    network, not once per run that shares it), and the lip_T of the training sets marked in
    ``lip_T`` (a sweep marks each training set once); a failure is left to the jobs, which
    certify again and record it."""
    from threadpoolctl import threadpool_limits

    from bench.pipeline.execute import immersion_constant, network_certificates
    from bench.pipeline.fitcache import load_fit

    try:
        observers, datasets = [], []
        for spec, key in zip(specs, keys):
            obs = spec.build_observer()
            if load_fit(spec.cache_dir, key, obs) is None:  # type: ignore[arg-type]
                return
            observers.append(obs)
            datasets.append(dataset_for(spec))
        with threadpool_limits(1):
            network_certificates(specs, [o.weights for o in observers], datasets,
                                 [o.lipsdp_log_multipliers() for o in observers])
            for spec, data, wanted in zip(specs, datasets, lip_T):
                if wanted:
                    immersion_constant(spec, data)
    except Exception:  # noqa: BLE001
        pass


def simulate_part(spec: RunSpec, part: str) -> None:
    """One part of a run's trajectories (``bench.data.datasets.simulated_part``: ``train``, ``test`` or
    ``val``) into the trajectory cache, a task of its own (a seed's training trajectory and its
    test trajectories take about as long). Recordings are not simulated. A simulation that
    fails (a blow-up) is left to the job, which records it as a failed row."""
    import bench.data.simulate as simulate_module

    if spec.system.recorded and not (part == "train" and spec.data.train_on == "model"):
        return
    simulate_module.CACHE_DIR = spec.cache_dir
    try:
        simulated_part(spec.system, spec.data, spec.seed, part, inputs_of(spec))
    except Exception:  # noqa: BLE001
        pass


def learn_gains(specs: list[RunSpec]) -> None:
    """Learn the input gains Psi of affine runs in stacks into the trajectory cache
    (:func:`bench.data.datasets.learn_input_gains_of`), where their data sets read them."""
    import torch

    import bench.data.simulate as simulate_module

    torch.set_num_threads(1)
    simulate_module.CACHE_DIR = specs[0].cache_dir
    try:
        learn_input_gains_of([(s.system, s.kkl, s.data, s.noise, s.seed, inputs_of(s)) for s in specs])
    except Exception:  # noqa: BLE001 - each job learns its gain again and records a failure
        pass


# Input gains per task: enough to share a stack's fixed costs, few enough that the processes
# share the gains evenly (a gain's step is mostly arithmetic, so larger stacks gain little).
GAIN_STACK = 8


def gain_chunks(specs: Iterable[RunSpec], n_jobs: int) -> list[list[RunSpec]]:
    """The affine runs' distinct input gains (one run of each training set that learns one), in
    tasks of at most :data:`GAIN_STACK`, ordered by system so that a task's gains share a shape,
    and split into at least one task per process."""
    distinct: dict[str, RunSpec] = {}
    for spec in specs:
        if spec.kkl.mode == "affine" and spec.cache:
            distinct.setdefault(f"{data_key(spec)}{spec.kkl!r}{spec.noise!r}", spec)
    runs = sorted(distinct.values(), key=lambda s: repr((s.system, s.kkl, s.data)))
    if not runs:
        return []
    size = min(GAIN_STACK, -(-len(runs) // max(n_jobs, 1)))
    return [runs[i:i + size] for i in range(0, len(runs), size)]


def data_key(spec: RunSpec) -> str:
    """What a run's trajectories depend on (not its noise levels, nor its filter)."""
    return repr((spec.system, spec.data, spec.seed, spec.input, spec.test_input, str(spec.results_dir), spec.cache))


# Networks per certificate task: small enough for the two processes to share the certificates
# evenly (lip_exact's time varies tenfold between networks), large enough to keep the lower
# bounds' ascents stacked.
CERTIFY_GROUP = 3


# A stack's step costs a fixed part (the kernels' per-call overhead, whatever the stack's size)
# plus a part per network; the model takes the fixed part as worth this many networks (measured
# by ``python benchmarks/perf.py --only steps``: the step times at 18 and 70 networks). It decides
# only how a group is split and which stack starts first, never a number of a row.
STACK_OVERHEAD = 22.0


def _train_cost(spec: RunSpec) -> float:
    """The method's ``train_cost`` hint (time per network and step, wm = 1) times the epochs
    and steps per epoch: what one network of the stack costs, in wm steps."""
    # (m is filled in from the system's default when the run's config is resolved)
    samples = spec.data.labels or spec.data.m - spec.data.n_val()  # as bench.data.datasets._training_part splits
    steps = spec.train.epochs * -(-samples // spec.train.batch_size)
    return getattr(type(spec.method), "train_cost", 1.0) * steps


def stack_seconds(size: int, cost: float) -> float:
    """A stack's relative time: ``cost`` (:func:`_train_cost`) times its size plus the fixed part."""
    return cost * (size + STACK_OVERHEAD)


def stack_chunks(groups: dict[Any, tuple[list[str], float]], n_jobs: int, max_stack: int) -> list[list[str]]:
    """The stacks to train: each group (one architecture's networks, ``(keys, cost)``) in stacks of
    at most ``max_stack`` networks, and split further, up to one stack per process, while it
    would take more than a process's share of the whole (:func:`stack_seconds`); groups of fewer
    than 16 networks are not split for that (the fixed part of a step dominates)."""
    share = sum(stack_seconds(len(keys), cost) for keys, cost in groups.values()) / max(n_jobs, 1)
    chunks: list[list[str]] = []
    for keys, cost in groups.values():
        n_chunks = -(-len(keys) // max_stack)
        while (n_chunks < min(n_jobs, len(keys) // 8)
               and stack_seconds(-(-len(keys) // n_chunks), cost) > share * (1 + 1e-9)):
            n_chunks += 1
        size = -(-len(keys) // n_chunks)
        chunks += [keys[i:i + size] for i in range(0, len(keys), size)]
    return chunks


def pending(specs: Iterable[RunSpec]) -> Iterator[RunSpec]:
    """The specs still to run: forced, or without an ok row in their table (each table read
    once), in order, as they are found."""
    done: dict[Path, dict[str, float]] = {}
    for spec in specs:
        if _is_pending(spec, done):
            yield spec


def prefit(specs: list[RunSpec], n_jobs: int = 2, max_stack: int = 128,
           workers: Workers | None = None, prepared: dict[tuple[str, str], Any] | None = None) -> dict[str, Any]:
    """Prepare the data of ``specs`` (each distinct data set once) and train, in stacks, the
    networks that have neither an ok row nor a cached fit, then certify them; in ``workers``
    (made here if None). The stacks start longest first; a finished stack's certificates are
    tasks that whichever process is free takes. ``prepared`` holds the simulations submitted
    already (:func:`simulate_parts`)."""
    own = workers is None
    workers = workers if workers is not None else Workers(n_jobs)
    try:
        return _prefit(specs, max_stack, workers, {} if prepared is None else prepared)
    finally:
        if own:
            workers.close()


def _parts(spec: RunSpec) -> list[tuple[str, str]]:
    """The simulated parts a run needs, by data set (the validation trajectory is the
    model-based filters' only)."""
    data = data_key(spec)
    return [(data, part) for part in SIMULATED_PARTS if part != "val" or spec.method.validates_on_trajectory]


def simulate_parts(spec: RunSpec, workers: Workers, prepared: dict[tuple[str, str], Any]) -> None:
    """Submit the simulations of a run's data set (:func:`simulate_part`) not in ``prepared``
    yet, and note them there (each distinct data set's parts once)."""
    for data, part in _parts(spec):
        if (data, part) not in prepared:
            prepared[data, part] = workers.submit(simulate_part, spec, part)


def _prefit(specs: list[RunSpec], max_stack: int, workers: Workers,
            prepared: dict[tuple[str, str], Any]) -> dict[str, Any]:
    from bench.config.identity import training_id

    start = time.perf_counter()
    # The runs still to do: the trajectories of each new data set among them are submitted as
    # soon as it is found, so that the workers simulate while this process works out what to
    # train.
    todo: dict[str, RunSpec] = {}
    runs = []
    for spec in pending(s for s in specs if s.cache):
        runs.append(spec)
        simulate_parts(spec, workers, prepared)
        if not spec.method.stacks or spec.kkl.mode == "hyper":  # hyper: trains in its job
            continue
        key = training_id(spec)
        if not fit_path(spec.cache_dir, key).exists():
            todo.setdefault(key, spec)
    groups: dict[Any, list[str]] = defaultdict(list)
    for key, spec in todo.items():
        method = {k: v for k, v in spec.method.values().items() if k not in ("gamma", "weight")}
        arch = (type(spec.method), repr(method), tuple(sorted(asdict(spec.train).items())),
                spec.data.m, spec.data.val_fraction, spec.kkl.n_z, spec.system.n, str(spec.results_dir))
        groups[arch].append(key)
    chunks = stack_chunks({a: (keys, _train_cost(todo[keys[0]])) for a, keys in groups.items()},
                          workers.n_jobs, max_stack)
    for f in prepared.values():
        f.result()
    # The input gains next, in stacks on every process: the data sets of the networks' stacks
    # (and of the jobs) read them from the cache.
    for f in [workers.submit(learn_gains, chunk) for chunk in gain_chunks(runs, workers.n_jobs)]:
        f.result()
    if not chunks:
        return {"trained": 0, "stacks": 0, "seconds": time.perf_counter() - start}
    print(f"[prefit] training {counted(len(todo), 'network')} in {counted(len(chunks), 'stack')} on "
          f"{counted(min(workers.n_jobs, len(chunks)), 'process', 'processes')}", file=sys.stderr)
    # Longest first (:func:`stack_seconds`): the processes take the stacks in turn, and a long one
    # last would keep one process busy while the other idles.
    chunks.sort(key=lambda c: -stack_seconds(len(c), _train_cost(todo[c[0]])))
    trains = {workers.submit(_train_chunk, [todo[k] for k in chunk], chunk,
                             f"stack {i + 1}/{len(chunks)} ({len(chunk)} nets)"): chunk
              for i, chunk in enumerate(chunks)}
    certs = []
    lip_T_done: set[str] = set()  # the training sets whose lip_T a certificate task computes (once each)
    for f in as_completed(trains):
        chunk = trains[f]
        trained = [chunk[i] for i in f.result()]
        for i in range(0, len(trained), CERTIFY_GROUP):
            part = trained[i:i + CERTIFY_GROUP]
            firsts = []
            for k in part:  # a training set: the data set and the filter that made z from it
                training_set = f"{data_key(todo[k])}{todo[k].kkl!r}"
                firsts.append(training_set not in lip_T_done)
                lip_T_done.add(training_set)
            certs.append(workers.submit(_certify, [todo[k] for k in part], part, firsts))
    for f in certs:
        f.result()
    seconds = time.perf_counter() - start
    print(f"[prefit] done in {seconds:.1f} s", file=sys.stderr)
    return {"trained": len(todo), "stacks": len(chunks), "seconds": seconds}


def counted(n: int, noun: str, plural: str | None = None) -> str:
    """``1 stack``, ``2 stacks``: a count and its noun."""
    return f"{n} {noun if n == 1 else plural or noun + 's'}"


def expand(overrides: Sequence[str], parsed: dict[str, Any] | None = None) -> list[list[str]]:
    """The jobs of a sweep: every combination of its sweeping overrides (``gamma=1,10``), in
    Hydra's basic sweeper's order (a later override of a key replaces an earlier one; the
    experiment's ``hydra.sweeper.params`` come first). Parsed by Hydra's public override parser;
    ``parsed`` (an override's text -> its parse) is a cache shared by the calls of one sweep,
    whose jobs repeat the same overrides."""
    import itertools

    from hydra.core.override_parser.overrides_parser import OverridesParser

    parsed = {} if parsed is None else parsed
    missing = [o for o in dict.fromkeys(overrides) if o not in parsed]
    if missing:
        parsed.update(zip(missing, OverridesParser.create().parse_overrides(missing)))
    lists: dict[str, list[str]] = {}
    for o in (parsed[text] for text in overrides):
        key = o.get_key_element()
        if o.is_sweep_override():
            if not o.is_discrete_sweep():
                raise ConfigError(f"{key}: only lists of values sweep here (a range or interval "
                                  f"needs hydra/sweeper=optuna); got {o.input_line.split('=', 1)[1]}")
            lists[key] = [f"{key}={v}" for v in o.sweep_string_iterator()]
        else:
            lists[key] = [f"{key}={o.get_value_element_as_str()}"]
    return [list(job) for job in itertools.product(*lists.values())]


@dataclass
class SweepContext:
    """What a worker needs to compose and run a sweep's jobs: Hydra's context and global state
    (handed to the workers as Hydra's joblib launcher hands them, by cloudpickle: Hydra's plugin
    scan defines its classes anew, which plain pickle refuses), the sweep's config and the task,
    named by module and name. Each process composes its jobs itself (:meth:`compose`)."""

    hydra_context: Any
    master: DictConfig
    task_module: str
    task_name: str
    singleton_state: Any
    composer: Composer | None = field(default=None, repr=False, compare=False)

    @classmethod
    def of(cls, hydra_context: Any, master: DictConfig, task_function: Any) -> SweepContext:
        from hydra.core.singleton import Singleton

        module = task_function.__module__
        if module == "__main__":  # ``python -m bench.run``: the module it was started as
            spec = getattr(sys.modules["__main__"], "__spec__", None)
            module = spec.name if spec is not None else module
        return cls(hydra_context, master, module, task_function.__qualname__, Singleton.get_state())

    def __getstate__(self) -> dict[str, Any]:
        return {**self.__dict__, "composer": None}  # each process composes its own

    def _composer(self) -> Composer:
        if self.composer is None:
            self.composer = Composer(self.hydra_context.config_loader, self.master)
        return self.composer

    def compose(self, overrides: Sequence[str]) -> DictConfig:
        """A job's config, as ``load_sweep_config`` composes it (:class:`Composer`)."""
        return self._composer().compose(overrides)

    def selection(self, overrides: Sequence[str]) -> Any:
        """A job's group selection (:meth:`Composer.selection`)."""
        return self._composer().selection(overrides)

    def packed(self) -> bytes:
        """This context as bytes for the workers (made once per sweep, unpacked once per worker)."""
        import cloudpickle

        return cloudpickle.dumps(self)

    def enter(self) -> Any:
        """Set Hydra's global state in this process; the task function."""
        from hydra.core.singleton import Singleton
        from hydra.core.utils import setup_globals

        setup_globals()
        Singleton.set_state(self.singleton_state)
        return getattr(importlib.import_module(self.task_module), self.task_name)


_UNPACKED: dict[bytes, SweepContext] = {}


def unpacked(ctx: SweepContext | bytes) -> SweepContext:
    """A context handed to a worker (:meth:`SweepContext.packed`), unpacked once per process."""
    import pickle

    if isinstance(ctx, SweepContext):
        return ctx
    if ctx not in _UNPACKED:
        _UNPACKED.clear()
        _UNPACKED[ctx] = pickle.loads(ctx)
    return _UNPACKED[ctx]


def compose_job(ctx: SweepContext, overrides: Sequence[str], idx: int) -> DictConfig:
    """One job's config, as Hydra composes it (:meth:`SweepContext.compose`), with its id and
    number set as Hydra's launchers set them."""
    from omegaconf import open_dict

    cfg = ctx.compose(overrides)
    with open_dict(cfg):
        cfg.hydra.job.id = f"{cfg.hydra.job.name}_{idx}"
        cfg.hydra.job.num = idx
    return cfg


def _composed(ctx: SweepContext | bytes, jobs: list[tuple[int, list[str]]]) -> list[tuple[int, Any, Any]]:
    from hydra.errors import HydraException
    from omegaconf.errors import OmegaConfBaseException

    from bench.config.spec import hydra_error_line

    ctx = unpacked(ctx)
    ctx.enter()
    out: list[tuple[int, Any, Any]] = []
    for idx, overrides in jobs:
        try:
            cfg = compose_job(ctx, overrides, idx)
        except (HydraException, OmegaConfBaseException) as exc:
            out.append((idx, None, hydra_error_line(exc)))
            continue
        try:
            out.append((idx, cfg, spec_of(cfg)))
        except ConfigError as exc:
            out.append((idx, cfg, str(exc)))
    return out


# Jobs per job task.
JOBS_PER_TASK = 4


def compose_all(ctx: SweepContext, job_overrides: Sequence[Sequence[str]], initial_job_idx: int,
                workers: Workers, prepared: dict[tuple[str, str], Any] | None = None,
                ) -> tuple[list[DictConfig], list[RunSpec]]:
    """Every job's config and checked spec, composed here (once per group selection:
    :class:`bench.sweep.compose.Composer`) while the workers simulate: each checked job's
    trajectories are submitted as soon as it is known (into ``prepared``, as
    :func:`simulate_parts` does). A bad input raises :class:`ConfigError` naming the job (only
    trajectory cache entries exist by then: no row)."""
    from collections import deque

    jobs = [(initial_job_idx + i, list(o)) for i, o in enumerate(job_overrides)]
    parallel = workers.n_jobs > 1
    prepared = {} if prepared is None else prepared
    results: list[tuple[int, Any, Any]] = []
    sims: deque[tuple[RunSpec, str, tuple[str, str]]] = deque()
    done_ids: dict[Path, dict[str, float]] = {}

    def submit_queued() -> None:  # (in the order found; the workers' pool keeps that order)
        while sims:
            spec, part, key = sims.popleft()
            prepared[key] = workers.submit(simulate_part, spec, part)

    for a in range(0, len(jobs), JOBS_PER_TASK):
        part = _composed(ctx, jobs[a:a + JOBS_PER_TASK])
        results.extend(part)
        for _idx, _cfg, spec in part:
            if isinstance(spec, str) or not spec.cache or not parallel or not _is_pending(spec, done_ids):
                continue
            for key in _parts(spec):
                if key not in prepared:
                    prepared[key] = None  # (queued)
                    sims.append((spec, key[1], key))
        if parallel and workers.ready():  # (queued until the workers have started: composing goes on)
            submit_queued()
    for idx, _cfg, spec in results:
        if isinstance(spec, str):
            raise ConfigError(f"{spec} ({job_label(idx, job_overrides, initial_job_idx)})")
    submit_queued()  # the rest (the workers simulate while the networks are planned)
    return [r[1] for r in results], [r[2] for r in results]


def job_label(idx: int, job_overrides: Sequence[Sequence[str]], initial_job_idx: int = 0) -> str:
    """``job N: KEY=VALUE ...``, the overrides that tell job ``idx`` from the sweep's others."""
    counts: dict[str, set[str]] = defaultdict(set)
    for job in job_overrides:
        for o in job:
            counts[o.split("=", 1)[0]].add(o)
    own = [o for o in job_overrides[idx - initial_job_idx] if len(counts[o.split("=", 1)[0]]) > 1]
    return f"job {idx}: {' '.join(own)}" if own else f"job {idx}"


def _is_pending(spec: RunSpec, done: dict[Path, dict[str, float]]) -> bool:
    """Whether a run is still to do (forced, or no ok row in its table; each table read once)."""
    from bench.config.identity import run_id

    table = spec.results_dir / TABLE_NAME
    if table not in done:
        done[table] = ok_run_ids(table)
    return spec.force or run_id(spec) not in done[table]


class JobFailed(RuntimeError):
    """A job's exception, carried back from a worker process with its own type and message."""


WORKER_DIED = "a worker process died (killed, or out of memory?)"


def worker_failed_row(spec: RunSpec, cfg: DictConfig) -> float:
    """A job whose worker died twice: its failed row (``failed:worker``, listed in the sweep's
    ``failed_runs.txt`` as any failed run) unless the table holds its ok row already (the job
    finished before the worker died); the job's value, as a run's (NaN for a failed one)."""
    import math

    from bench.config.identity import run_id
    from bench.pipeline.execute import base_row
    from bench.store.results import append_row

    rid = run_id(spec)
    table = spec.results_dir / TABLE_NAME
    done = ok_run_ids(table)
    if rid in done:
        return done[rid]
    sweep_dir = Path(str(cfg.hydra.sweep.dir))
    run_dir = sweep_dir / str(cfg.hydra.sweep.subdir)
    append_row(table, {**base_row(spec, rid, run_dir), "status": "failed:worker"})
    with open(sweep_dir / "failed_runs.txt", "a") as fh:
        fh.write(f"{rid} failed:worker {run_dir}\n")
    print(f"[failed:worker] {spec.system.name} {spec.method_name} seed={spec.seed}: {WORKER_DIED}, twice, "
          f"while this job ran -> {rid}", file=sys.stderr)
    return math.nan


def _run_jobs(ctx: SweepContext | bytes, jobs: list[tuple[int, list[str]]], lockstep: bool = False,
              ) -> list[tuple[int, bool, Any]]:
    """Run some jobs, given by their overrides: each composed here (as the launcher composed it
    to check it) and run as Hydra's launchers run a job (``hydra.core.utils.run_job``); with
    ``lockstep`` (the model-based filters' tasks) their estimates are first computed in one
    lockstep. (index, completed, the task's return value or the job's exception) for each."""
    from hydra.core.utils import run_job

    from bench.pipeline.execute import estimate_ahead
    from bench.stages import stage
    from methods.kalman_base import forget_ahead

    ctx = unpacked(ctx)
    task = ctx.enter()
    with stage("compose"):
        composed = [(idx, compose_job(ctx, overrides, idx)) for idx, overrides in jobs]
    if lockstep:  # (the other jobs' configs are resolved once, by the task)
        todo = list(pending(s for s in (spec_of(cfg) for _, cfg in composed) if s.method.lockstep))
        if len(todo) > 1:
            estimate_ahead(todo)
    out = []
    for idx, cfg in composed:
        with stage("hydra"):  # run_job sets the job's HydraConfig itself, as under Hydra's basic launcher
            ret = run_job(hydra_context=ctx.hydra_context, task_function=task, config=cfg,
                          job_dir_key="hydra.sweep.dir", job_subdir_key="hydra.sweep.subdir")
        try:
            out.append((idx, True, ret.return_value))
        except Exception as exc:  # noqa: BLE001 - a failed job's value is its exception
            out.append((idx, False, JobFailed(f"{type(exc).__name__}: {exc}")))
    forget_ahead()
    return out


# Jobs per job task, at most (a task holds jobs of one group selection).
JOBS_PER_RUN_TASK = 32


def job_tasks(specs: list[RunSpec], n_jobs: int, selections: Sequence[Any] | None = None,
              ) -> list[tuple[list[int], bool]]:
    """The job phase's tasks (lists of job positions, and whether they estimate in lockstep):
    the model-based filters' jobs of one method and system in ``n_jobs`` shares (each share
    estimated in one lockstep); every other job in tasks of one group selection
    (``selections[i]``, job i's; a worker composes each selection it meets once) of at most
    :data:`JOBS_PER_RUN_TASK`, each selection in at least ``n_jobs`` tasks (so that a selection of
    a few long jobs, a particle filter's on a long recording, runs on every process); longest
    first."""
    lockstep: dict[tuple, list[int]] = {}
    others: dict[Any, list[int]] = {}
    for i, spec in enumerate(specs):
        if spec.method.lockstep:
            lockstep.setdefault((type(spec.method), spec.system.name), []).append(i)
        else:
            others.setdefault(None if selections is None else selections[i], []).append(i)
    tasks = []
    for idx in lockstep.values():
        size = max(-(-len(idx) // n_jobs), 1)
        tasks += [idx[a:a + size] for a in range(0, len(idx), size)]
    tasks.sort(key=len, reverse=True)
    rest = []
    for idx in others.values():  # a selection's jobs in at least n_jobs tasks: a few long jobs share the processes
        size = min(JOBS_PER_RUN_TASK, max(-(-len(idx) // n_jobs), 1))
        rest += [idx[a:a + size] for a in range(0, len(idx), size)]
    rest.sort(key=len, reverse=True)
    return [(task, True) for task in tasks] + [(task, False) for task in rest]


def record_run_ids(path: str | Path, job_overrides: Sequence[Sequence[str]], specs: list[RunSpec],
                   initial_job_idx: int = 0) -> None:
    """Add each job's overrides and run id to the JSON file ``path`` (``{job number: [overrides,
    run id]}``, merged with what earlier launches of the sweep wrote)."""
    import json

    from bench.config.identity import run_id

    path = Path(path)
    try:
        known = json.loads(path.read_text()) if path.is_file() else {}
    except (OSError, ValueError):
        known = {}
    known = known if isinstance(known, dict) else {}
    known.update({str(initial_job_idx + i): [list(job_overrides[i]), run_id(spec)] for i, spec in enumerate(specs)})
    write_atomically(path, lambda tmp: tmp.write_text(json.dumps(known)))


def run_batched(ctx: SweepContext, job_overrides: Sequence[Sequence[str]], initial_job_idx: int = 0,
                n_jobs: int = 2, max_stack: int = 128, workers: Any = None, run_ids_file: str | None = None,
                ) -> list[tuple[int, bool, Any, DictConfig]]:
    """A sweep, batched: compose and check every job (:func:`compose_all`), simulate, train and
    certify what is missing (:func:`prefit`), then run the jobs, in ``workers`` (local worker
    processes, :class:`bench.sweep.pool.Workers`, unless another executor with its interface is given:
    :class:`bench.sweep.pool.SubmititWorkers`). (index, completed, value, config) of each job, in
    order. A bad input raises :class:`ConfigError` before anything runs. With ``run_ids_file``,
    every checked job's run id is recorded there before any runs (:func:`record_run_ids`)."""
    from tqdm.auto import tqdm

    from bench.stages import stage

    with workers if workers is not None else Workers(n_jobs) as workers:
        workers.start_soon()  # the workers' server imports torch while this process composes
        prepared: dict[tuple[str, str], Any] = {}
        with stage("compose"):
            configs, specs = compose_all(ctx, job_overrides, initial_job_idx, workers, prepared)
        if run_ids_file:
            record_run_ids(run_ids_file, job_overrides, specs, initial_job_idx)
        try:
            prefit(specs, max_stack=max_stack, workers=workers, prepared=prepared)
        except BrokenProcessPool:  # a worker died (killed, or out of memory): each job fits itself
            print(f"warning: {WORKER_DIED} while the networks trained; each job trains its own", file=sys.stderr)
            workers.restart()
        tasks = job_tasks(specs, workers.n_jobs, [ctx.selection(o) for o in job_overrides])
        packed = ctx.packed() if workers.n_jobs > 1 else ctx
        bar = tqdm(total=len(specs), desc="jobs", unit="run", disable=None, leave=False, mininterval=0.5)
        results: list[tuple[int, bool, Any]] = []
        for attempt in range(2):  # a broken pool: its unfinished tasks once more, in new workers
            futures = {workers.submit(_run_jobs, packed, [(initial_job_idx + i, list(job_overrides[i])) for i in task],
                                      lockstep): (task, lockstep) for task, lockstep in tasks}
            broken = []
            for f in as_completed(futures):
                try:
                    part = f.result()
                except BrokenProcessPool:
                    broken.append(futures[f])
                    continue
                bar.update(len(part))
                results += part
            if not broken:
                break
            tasks = broken
            workers.restart()
            again = "running its unfinished jobs again in new workers" if attempt == 0 else "recording its jobs as failed"
            print(f"warning: {WORKER_DIED}; {again}", file=sys.stderr)
        else:  # died twice: each unfinished job is a failed row, and the sweep goes on to its end
            for task, _ in tasks:
                for i in task:
                    results.append((initial_job_idx + i, True, worker_failed_row(specs[i], configs[i])))
                    bar.update(1)
        bar.close()
    results.sort(key=lambda r: r[0])
    return [(idx, ok, value, configs[idx - initial_job_idx]) for idx, ok, value in results]
