"""Batched training of a sweep: every network the sweep needs and the fit cache lacks
is trained in stacks of one architecture (``methods.base.fit_together``), each member with its
own data, initialization and minibatch order, and written to the fit cache; the sweep's jobs
then only evaluate. Stacks are spread over processes to use every core. A :func:`session`
trains the networks of several sweeps together (the batched launcher plans each sweep first)."""

from __future__ import annotations

import sys
import threading
import time
import warnings
from collections import defaultdict
from collections.abc import Callable, Iterable, Iterator, Sequence
from concurrent.futures import as_completed
from contextlib import contextmanager
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

from omegaconf import DictConfig

from bench.config import RunSpec, resolve
from bench.data import SIMULATED_PARTS, dataset_for, simulated_part
from bench.fitcache import fit_path, save_fit
from bench.pool import SHARED, Workers
from bench.results import TABLE_NAME, ok_run_ids
from methods.base import NeuralMethodConfig
from methods.kalman_base import KalmanConfig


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


def _certify(specs: list[RunSpec], keys: list[str]) -> None:
    """Certify trained networks from the fit cache into the certificate cache (once per
    network, not once per run that shares it), and their training sets' lip_T; a failure is
    left to the jobs, which certify again and record it."""
    from threadpoolctl import threadpool_limits

    from bench.fitcache import load_fit
    from bench.pipeline import immersion_constant, network_certificates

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
            for spec, data in zip(specs, datasets):
                immersion_constant(spec, data)
    except Exception:  # noqa: BLE001
        pass


def simulate_part(spec: RunSpec, part: str) -> None:
    """One part of a run's trajectories (``bench.data.simulated_part``: ``train``, ``test`` or
    ``val``) into the trajectory cache, a task of its own (a seed's training trajectory and its
    test trajectories take about as long). Recordings are not simulated. A simulation that
    fails (a blow-up) is left to the job, which records it as a failed row."""
    import bench.simulate as simulate_module

    if spec.system.recorded and not (part == "train" and spec.data.train_on == "model"):
        return
    simulate_module.CACHE_DIR = spec.cache_dir
    try:
        simulated_part(spec.system, spec.data, spec.seed, part)
    except Exception:  # noqa: BLE001
        pass


def data_key(spec: RunSpec) -> str:
    """What a run's trajectories depend on (not its noise levels, nor its filter)."""
    return repr((spec.system, spec.data, spec.seed, str(spec.results_dir), spec.cache))


# Networks per certificate task: small enough for the two processes to share the certificates
# evenly (lip_exact's time varies tenfold between networks), large enough to keep the lower
# bounds' ascents stacked.
CERTIFY_GROUP = 3


# A stack's step costs a fixed part (the kernels' per-call overhead, whatever the stack's size)
# plus a part per network (``python -m bench.perf --only steps``, wm at batch 64 on this project's
# machine: 0.75-0.88 ms a step at 18 networks, 1.67-1.73 ms at 70, a fixed part worth 24-36
# networks in those two runs). The model takes it as worth this many (set from an earlier run; it
# decides only how a group is split and which stack starts first).
STACK_OVERHEAD = 22.0


def _train_cost(spec: RunSpec) -> float:
    """The method's ``train_cost`` hint (time per network and step, wm = 1) times the epochs
    and steps per epoch: what one network of the stack costs, in wm steps."""
    m = spec.data.m  # filled in from the system's default when the run's config is resolved
    samples = m - int(round(spec.data.val_fraction * m))  # as bench.data._training_part splits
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
    from bench.identity import run_id

    done: dict[Path, dict[str, float]] = {}
    for spec in specs:
        table = spec.results_dir / TABLE_NAME
        if table not in done:
            done[table] = ok_run_ids(table)
        if spec.force or run_id(spec) not in done[table]:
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
    return [(data, part) for part in SIMULATED_PARTS if part != "val" or isinstance(spec.method, KalmanConfig)]


def simulate_parts(spec: RunSpec, workers: Workers, prepared: dict[tuple[str, str], Any]) -> None:
    """Submit the simulations of a run's data set (:func:`simulate_part`) not in ``prepared``
    yet, and note them there (each distinct data set's parts once)."""
    for data, part in _parts(spec):
        if (data, part) not in prepared:
            prepared[data, part] = workers.submit(simulate_part, spec, part)


def _prefit(specs: list[RunSpec], max_stack: int, workers: Workers,
            prepared: dict[tuple[str, str], Any]) -> dict[str, Any]:
    from bench.identity import training_id

    start = time.perf_counter()
    # The runs still to do: the trajectories of each new data set among them are submitted as
    # soon as it is found, so that the workers simulate while this process works out what to
    # train.
    todo: dict[str, RunSpec] = {}
    for spec in pending(s for s in specs if s.cache):
        simulate_parts(spec, workers, prepared)
        if not isinstance(spec.method, NeuralMethodConfig):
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
    if not chunks:
        return {"trained": 0, "stacks": 0, "seconds": time.perf_counter() - start}
    print(f"[prefit] training {len(todo)} networks in {len(chunks)} stacks on "
          f"{min(workers.n_jobs, len(chunks))} processes", file=sys.stderr)
    # Longest first (:func:`stack_seconds`): the processes take the stacks in turn, and a long one
    # last would keep one process busy while the other idles.
    chunks.sort(key=lambda c: -stack_seconds(len(c), _train_cost(todo[c[0]])))
    trains = {workers.submit(_train_chunk, [todo[k] for k in chunk], chunk,
                             f"stack {i + 1}/{len(chunks)} ({len(chunk)} nets)"): chunk
              for i, chunk in enumerate(chunks)}
    certs = []
    for f in as_completed(trains):
        chunk = trains[f]
        trained = [chunk[i] for i in f.result()]
        for i in range(0, len(trained), CERTIFY_GROUP):
            part = trained[i:i + CERTIFY_GROUP]
            certs.append(workers.submit(_certify, [todo[k] for k in part], part))
    for f in certs:
        f.result()
    seconds = time.perf_counter() - start
    print(f"[prefit] done in {seconds:.1f} s", file=sys.stderr)
    return {"trained": len(todo), "stacks": len(chunks), "seconds": seconds}


@dataclass
class Plan:
    """One sweep's jobs (their checked specs, and their composed configs or how to compose
    them) and what its jobs need in a worker (:data:`bench.pool.SHARED`, inherited at fork),
    with the launcher's settings."""

    job_configs: list[DictConfig]
    specs: list[Any]
    hydra_context: Any
    task_function: Any
    singleton_state: Any
    n_jobs: int
    max_stack: int
    compose: Callable[[], list[DictConfig]] | None = None  # the job configs, if not composed yet

    def composed(self) -> list[DictConfig]:
        """The job configs, composed now if they were not (in the Hydra state of the sweep)."""
        if not self.job_configs and self.compose is not None:
            from hydra.core.singleton import Singleton

            saved = Singleton.get_state()
            Singleton.set_state(self.singleton_state)
            try:
                self.job_configs = self.compose()
            finally:
                Singleton.set_state(saved)
        return self.job_configs


class Session:
    """Sweeps of one process launched as one. While :attr:`planning`, a batched launch records
    its jobs with the specs its sweeper checked (:meth:`add`), running nothing; the trajectories
    of each planned sweep are simulated meanwhile, in worker processes of their own.
    :meth:`prefit` then trains the networks of all planned sweeps together (:func:`prefit`:
    stacks across sweeps, so one architecture's networks of every sweep share one loop and the
    processes stay busy across a sweep's end) and certifies them, while this process composes the
    jobs' configs. The sweeps' launches then run their jobs in workers forked once every plan is
    known (they inherit the plans): the first launch submits the jobs of every sweep
    (:attr:`jobs`), each launch collects its own. The first planned sweep's launcher settings
    (``n_jobs``, ``max_stack``) are the session's."""

    def __init__(self) -> None:
        self.planning = True
        self.plans: dict[tuple, Plan] = {}
        self.checked: set[tuple] = set()  # the sweeps the sweeper checked while planning
        self.validated: set[tuple[str, ...]] = set()  # the command lines bench.run checked while planning
        self.specs: dict[tuple, RunSpec] = {}  # (sweep dir, a job's overrides) -> its spec, as checked
        self.workers: Any = None  # the jobs' workers, from the end of prefit
        self.jobs: dict[tuple, list[Any]] = {}  # per plan, its job tasks' futures (once started)
        self._sims: Workers | None = None  # the simulations' (forked before torch is imported)
        self._prep: Workers | None = None  # the stacks' and the certificates' (forked after)
        self._prepared: dict[tuple[str, str], Any] = {}

    def add(self, key: tuple, plan: Plan) -> None:
        """Record a planned sweep and submit the simulations its runs need.

        The simulations are submitted before the runs still to do are known: which runs are done
        is read from their ids, which hash the suite's sources (about 0.4 s, once per process),
        and the workers simulate meanwhile. Those no pending run needs are then cancelled if they
        have not started (the trajectories of a finished sweep are usually cached: loading them
        costs milliseconds). A sweep launched on its own is a session of one plan
        (:func:`run_alone`).

        The simulations' workers are forked at the first plan's, before this process imports
        torch (a sweep's records are checked without it): they simulate while it imports torch
        and the training's modules (:meth:`prefit`), about a second, which the stacks' workers,
        forked after, then inherit."""
        self.plans[key] = plan
        if self._sims is None:
            self._sims = Workers(plan.n_jobs)
        early: dict[tuple[str, str], Any] = {}
        for spec in plan.specs if self._sims.n_jobs > 1 else ():  # (one process: nothing runs meanwhile)
            for k in _parts(spec) if spec.cache else ():
                if k not in self._prepared and k not in early:
                    early[k] = self._sims.submit(simulate_part, spec, k[1])
        todo = list(pending(s for s in plan.specs if s.cache))
        needed = {k for spec in todo for k in _parts(spec)}
        for k, future in early.items():
            if k in needed or not future.cancel():
                self._prepared[k] = future
        for spec in todo:
            simulate_parts(spec, self._sims, self._prepared)

    def prefit(self) -> dict[str, Any]:
        self.planning = False
        if not self.plans:
            return {}
        first = next(iter(self.plans.values()))
        specs = [s for plan in self.plans.values() for s in plan.specs]
        import_training()  # while the simulations run; the stacks' workers inherit it
        self._prep = Workers(first.n_jobs)
        # The prefit waits on its workers in a thread, while this one composes the jobs' configs
        # (not needed before the jobs run)
        done: dict[str, Any] = {}

        def train() -> None:
            try:
                done["report"] = prefit(specs, max_stack=first.max_stack, workers=self._prep,
                                        prepared=self._prepared)
            except BaseException as exc:  # noqa: BLE001 - raised below, in this thread
                done["error"] = exc

        trainer = threading.Thread(target=train, name="prefit")
        trainer.start()
        try:
            from bench.stages import stage

            for plan in self.plans.values():
                with stage("compose"):
                    plan.composed()
        finally:
            trainer.join()
            self._prep.close()
            if self._sims is not None:
                self._sims.close()
        if "error" in done:
            raise done["error"]
        report = done["report"]
        SHARED["plans"] = self.plans  # before the jobs' workers fork, at their first task
        self.workers = Workers(first.n_jobs)
        return report

    def close(self) -> None:
        for workers in (self._sims, self._prep, self.workers):
            if workers is not None:
                workers.close()
        SHARED.clear()


def import_training() -> None:
    """Import torch and the modules the stacks, the certificates and the jobs run (a sweep's
    configs are checked and its simulations started before them), so that workers forked after
    this inherit them instead of each importing them again."""
    import cvxpy  # noqa: F401 - LipSDP's (bench.lipschitz)
    import torch._dynamo  # noqa: F401 - torch, and what torch.optim's first optimizer imports: 0.9 s
    from scipy.signal import lfilter  # noqa: F401 - the KKL filter's (bench.kkl)

    import bench.pipeline  # noqa: F401
    import bench.train  # noqa: F401


def run_alone(key: tuple, plan: Plan) -> list[Any]:
    """One sweep as a session of its own (not the process's: :func:`planned` does not see it):
    its simulations start at once, its networks train while this process composes its jobs'
    configs, then its jobs run. Each job task's results, in order."""
    from hydra_plugins.kkl_batched_launcher.batched_launcher import submit_jobs

    alone = Session()
    try:
        alone.add(key, plan)
        alone.prefit()
        alone.jobs = submit_jobs(alone.plans, alone.workers)
        return [f.result() for f in alone.jobs[key]]
    finally:
        alone.close()


# Hydra's compositions of a sweep's config per choice of config groups (``load_sweep_config``,
# about 0.1 s each), kept for the sweeper's check and the launcher's jobs to share: by the
# sweep's config object (``id``, checked with ``is``), for the last few sweeps of the process.
# (Here, not in the launcher's module: Hydra's plugin scan executes a plugin's module again.)
_BASES: dict[int, tuple[DictConfig, dict[tuple[str, ...], DictConfig]]] = {}
_BASES_KEPT = 64


def sweep_base(config_loader: Any, master: DictConfig, groups: tuple[str, ...]) -> DictConfig:
    """``config_loader.load_sweep_config(master, groups)``, composed once per sweep and choice of
    config groups: the sweeper's check and the launcher share it. Never changed by either (the
    jobs get copies)."""
    entry = _BASES.get(id(master))
    if entry is None or entry[0] is not master:
        if len(_BASES) >= _BASES_KEPT:
            _BASES.pop(next(iter(_BASES)))
        entry = _BASES[id(master)] = (master, {})
    if groups not in entry[1]:
        entry[1][groups] = config_loader.load_sweep_config(master, list(groups))
    return entry[1][groups]


_SESSION: Session | None = None

# The spec of the batched job whose task is running, as the sweeper checked it.
_JOB_SPEC: list[RunSpec | None] = [None]


@contextmanager
def checked_spec_for_job(spec: RunSpec | None) -> Iterator[None]:
    """While a batched launcher's job runs its task: the job's spec as the sweeper checked it
    (:func:`checked_spec`), the spec of the same config (tested for every shipped experiment)."""
    _JOB_SPEC[0] = spec
    try:
        yield
    finally:
        _JOB_SPEC[0] = None


def checked_spec() -> RunSpec | None:
    """The running batched job's checked spec (:func:`checked_spec_for_job`), or None."""
    return _JOB_SPEC[0]


@contextmanager
def session() -> Iterator[Session]:
    """``with session() as s:`` launch the sweeps (planned), ``s.prefit()``, launch them again
    (the same command lines, in the same order: now they run)."""
    global _SESSION
    _SESSION = Session()
    try:
        yield _SESSION
    finally:
        _SESSION.close()
        _SESSION = None


def current_session() -> Session | None:
    return _SESSION


def planning() -> Session | None:
    """The session being planned, if any (its sweeps are checked and recorded, not run)."""
    return _SESSION if _SESSION is not None and _SESSION.planning else None


def planned(key: tuple) -> Plan | None:
    """The plan of a sweep (by :func:`plan_key`) that a running session has trained for."""
    if _SESSION is None or _SESSION.planning:
        return None
    return _SESSION.plans.get(key)


def plan_key(config: DictConfig, job_overrides: Sequence[Sequence[str]], initial_job_idx: int) -> tuple:
    return (str(config.hydra.sweep.dir), initial_job_idx, tuple(tuple(o) for o in job_overrides))
