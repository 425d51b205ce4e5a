"""``train.compile=on``: the written-out part of a training step compiled by ``torch.compile``.

A stacked step at the paper's sizes is a few hundred tiny tensor operations, each costing its
dispatch rather than its arithmetic. TorchInductor fuses the step's element-wise work into
generated C++ and, with ``cpp_wrapper``, calls the remaining library kernels (the batched products
and solves) from C++ instead of Python. What is compiled is a pure function of tensors: the
losses and the gradients a stack's step writes out (:func:`bench.training.relu_net.mse_and_grads`,
Wang–Manchester's direct-to-explicit map and its adjoint); autograd and the optimizer stay eager.

Compilation costs seconds per distinct shape (the stack's size, the batch, the last, shorter
batch), so it pays only over long trainings (the paper's batch-1 SGD); Inductor's on-disk cache
(``TORCHINDUCTOR_CACHE_DIR``, by default in the system's temporary folder) lets the jobs and
processes of a sweep reuse what one of them compiled. Where no C++ compiler works, a training asks
for compilation once per process, says so in one line, and trains eagerly (the same numbers, to
round-off).
"""

from __future__ import annotations

import logging
import os
import sys
from collections.abc import Callable
from typing import TypeVar

import torch

F = TypeVar("F", bound=Callable)

_compiled: dict[Callable, Callable] = {}
_usable: bool | None = None

# Inductor compiles in this process (no pool of compile workers beside a sweep's own processes).
os.environ.setdefault("TORCHINDUCTOR_COMPILE_THREADS", "1")


def compiled(fn: F) -> F:
    """``fn`` compiled once per process (fullgraph, C++ wrapper), or ``fn`` itself where
    compilation is not available here (:func:`usable`)."""
    if not usable():
        return fn
    if fn not in _compiled:
        # Inductor's notes on library kernels it calls as they are (e.g. eigh): not the user's concern
        logging.getLogger("torch._inductor").setLevel(logging.ERROR)
        _compiled[fn] = torch.compile(fn, fullgraph=True, options={"cpp_wrapper": True})
    return _compiled[fn]  # type: ignore[return-value]


def usable() -> bool:
    """Whether ``torch.compile`` works in this process: a tiny function compiled once; if that
    fails (no C++ compiler, an unsupported platform), one line on stderr and False."""
    global _usable
    if _usable is None:
        try:
            probe = torch.compile(lambda t: (t * 2.0).relu().sum(), fullgraph=True, options={"cpp_wrapper": True})
            _usable = bool(probe(torch.ones(3, dtype=torch.float64)) == 6.0)
        except Exception as exc:  # noqa: BLE001 - any failure of the compiler means: train eagerly
            _usable = False
            reason = str(exc).strip().splitlines()[0][:160] if str(exc).strip() else type(exc).__name__
            print(f"warning: train.compile=on: torch.compile is not available here ({reason}); "
                  "training eagerly", file=sys.stderr)
    return _usable
