"""Batched training of a sweep: every network the sweep needs and the fit cache lacks
is trained in stacks of one architecture (``methods.base.fit_together``), each member with its
own data, initialization and minibatch order, and written to the fit cache; the sweep's jobs
then only evaluate. Stacks are spread over processes to use every core."""

from __future__ import annotations

import sys
import time
import warnings
from collections import defaultdict
from dataclasses import asdict
from typing import Any

from omegaconf import DictConfig

from bench.config import RunSpec, resolve
from bench.data import dataset_for
from bench.fitcache import fit_path, save_fit
from bench.results import TABLE_NAME, ok_run_ids


def spec_of(job_config: DictConfig) -> RunSpec:
    """The checked spec of one job's composed config (``resolve`` sets its ``hydra`` node aside)."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return resolve(job_config)


def _train_chunk(specs: list[RunSpec], keys: list[str], desc: str) -> float:
    """Train one stack, write each member's fit and certificate to the cache (the certificate
    once per network here, not once per run that shares it)."""
    import torch

    from bench.pipeline import network_certificates
    from methods.base import fit_together

    torch.set_num_threads(1)
    kept = []
    for spec, key in zip(specs, keys):
        try:
            kept.append((spec, key, dataset_for(spec)))
        except Exception:  # noqa: BLE001 - the job records it as its own failed row
            continue
    if not kept:
        return 0.0
    specs, keys, datasets = (list(t) for t in zip(*kept))
    observers = [s.build_observer() for s in specs]
    start = time.perf_counter()
    reports = fit_together(observers, datasets, progress=True, desc=desc)  # type: ignore[arg-type]
    for spec, key, obs, rep in zip(specs, keys, observers, reports):
        save_fit(spec.cache_dir, key, obs, rep)  # type: ignore[arg-type]
    good = [i for i, rep in enumerate(reports) if rep.error is None]  # a failed fit: its job says so
    try:
        network_certificates([specs[i] for i in good], [observers[i].weights for i in good],
                             [datasets[i] for i in good], [observers[i].lipsdp_log_multipliers() for i in good])
    except Exception:  # noqa: BLE001 - each job certifies again and records a failure
        pass
    return time.perf_counter() - start


def _simulate(spec: RunSpec) -> None:
    """Into the caches; the data set itself is not sent back to the parent. A simulation that
    fails (a blow-up) is left to its job, which records it as a failed row."""
    try:
        dataset_for(spec)
    except Exception:  # noqa: BLE001
        pass


def _simulate_once(specs: list[RunSpec], n_jobs: int) -> None:
    """Simulate each distinct seed's trajectories once, seeds spread over the processes, into the
    trajectory cache, before the stacks start (they would otherwise all simulate the same seeds
    at the same time)."""
    distinct: dict[str, RunSpec] = {}
    for spec in specs:
        distinct.setdefault(repr((spec.system, spec.data, spec.seed, str(spec.results_dir))), spec)
    jobs = list(distinct.values())
    if n_jobs > 1 and len(jobs) > 1:
        from joblib import Parallel, delayed

        Parallel(n_jobs=min(n_jobs, len(jobs)))(delayed(_simulate)(s) for s in jobs)
    else:
        for spec in jobs:
            _simulate(spec)


def prefit(specs: list[RunSpec], n_jobs: int = 2, max_stack: int = 128) -> dict[str, Any]:
    """Train, in stacks, the networks of ``specs`` that have neither an ok row nor a cached fit."""
    from bench.identity import run_id, training_id
    from methods.base import NeuralMethodConfig

    todo: dict[str, RunSpec] = {}
    done: dict[Any, dict[str, float]] = {}
    for spec in specs:
        if not isinstance(spec.method, NeuralMethodConfig) or not spec.cache:
            continue
        table = spec.results_dir / TABLE_NAME
        if table not in done:
            done[table] = ok_run_ids(table)  # once per table, not once per spec
        if not spec.force and run_id(spec) in done[table]:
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
    for keys in groups.values():
        # a stack's step costs about the same for 18 networks as for 35: split a group across the
        # processes only when there are fewer groups than processes to keep them busy
        spread = 1 if len(groups) >= n_jobs else min(n_jobs, len(keys) // 8 or 1)
        n_chunks = max(-(-len(keys) // max_stack), spread)
        size = -(-len(keys) // n_chunks)
        chunks += [keys[i:i + size] for i in range(0, len(keys), size)]
    if not chunks:
        return {"trained": 0, "stacks": 0, "seconds": 0.0}
    start = time.perf_counter()
    _simulate_once(list(todo.values()), n_jobs)
    print(f"[prefit] training {len(todo)} networks in {len(chunks)} stacks on "
          f"{min(n_jobs, len(chunks))} processes", file=sys.stderr)
    # Longest first (a method's ``train_cost`` hint times the stack's size): the processes take
    # the stacks in turn, and a long one last would keep one process busy while the other idles.
    chunks.sort(key=lambda c: -len(c) * getattr(type(todo[c[0]].method), "train_cost", 1.0))
    jobs = [([todo[k] for k in chunk], chunk, f"stack {i + 1}/{len(chunks)} ({len(chunk)} nets)")
            for i, chunk in enumerate(chunks)]
    if n_jobs > 1 and len(jobs) > 1:
        from joblib import Parallel, delayed

        Parallel(n_jobs=min(n_jobs, len(jobs)))(delayed(_train_chunk)(*job) for job in jobs)
    else:
        for job in jobs:
            _train_chunk(*job)
    seconds = time.perf_counter() - start
    print(f"[prefit] done in {seconds:.1f} s", file=sys.stderr)
    return {"trained": len(todo), "stacks": len(chunks), "seconds": seconds}
