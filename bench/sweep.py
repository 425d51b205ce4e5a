"""Batched training of a sweep: every network the sweep needs and the fit cache lacks
is trained in stacks of one architecture (``methods.base.fit_together``), each member with its
own data, initialization and minibatch order, and written to the fit cache; the sweep's jobs
then only evaluate. Stacks are spread over processes to use every core."""

from __future__ import annotations

import sys
import time
import warnings
from collections import defaultdict
from collections.abc import Iterable, Iterator
from concurrent.futures import as_completed
from dataclasses import asdict
from pathlib import Path
from typing import Any

from omegaconf import DictConfig

from bench.config import RunSpec, resolve
from bench.data import SIMULATED_PARTS, dataset_for, simulated_part
from bench.fitcache import fit_path, save_fit
from bench.pool import Workers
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
           workers: Workers | None = None) -> dict[str, Any]:
    """Prepare the data of ``specs`` (each distinct data set once) and train, in stacks, the
    networks that have neither an ok row nor a cached fit, then certify them; in ``workers``
    (made here if None). The stacks start longest first; a finished stack's certificates are
    tasks that whichever process is free takes."""
    own = workers is None
    workers = workers if workers is not None else Workers(n_jobs)
    try:
        return _prefit(specs, max_stack, workers)
    finally:
        if own:
            workers.close()


def _prefit(specs: list[RunSpec], max_stack: int, workers: Workers) -> dict[str, Any]:
    from bench.identity import training_id

    start = time.perf_counter()
    # The runs still to do: the trajectories of each new data set among them are submitted as
    # soon as it is found, so that the workers simulate while this process works out what to
    # train.
    prepared: dict[tuple[str, str], Any] = {}
    todo: dict[str, RunSpec] = {}
    for spec in pending(s for s in specs if s.cache):
        data = data_key(spec)
        for part in SIMULATED_PARTS:
            if (data, part) not in prepared and (part != "val" or isinstance(spec.method, KalmanConfig)):
                prepared[data, part] = workers.submit(simulate_part, spec, part)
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
    chunks: list[list[str]] = []
    n_jobs = workers.n_jobs
    for keys in groups.values():
        # a stack's step costs about the same for 18 networks as for 35: split a group across the
        # processes only when there are fewer groups than processes to keep them busy
        spread = 1 if len(groups) >= n_jobs else min(n_jobs, len(keys) // 8 or 1)
        n_chunks = max(-(-len(keys) // max_stack), spread)
        size = -(-len(keys) // n_chunks)
        chunks += [keys[i:i + size] for i in range(0, len(keys), size)]
    for f in prepared.values():
        f.result()
    if not chunks:
        return {"trained": 0, "stacks": 0, "seconds": time.perf_counter() - start}
    print(f"[prefit] training {len(todo)} networks in {len(chunks)} stacks on "
          f"{min(n_jobs, len(chunks))} processes", file=sys.stderr)
    # Longest first (a method's ``train_cost`` hint times the stack's size): the processes take
    # the stacks in turn, and a long one last would keep one process busy while the other idles.
    chunks.sort(key=lambda c: -len(c) * getattr(type(todo[c[0]].method), "train_cost", 1.0))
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
