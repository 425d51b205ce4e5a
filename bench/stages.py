"""Stage timers for ``benchmarks.perf``'s profile of a sweep: where a sweep's time goes.

With ``KKL_PROFILE=PATH`` in the environment, every timed block appends one JSON line
``{"stage": NAME, "seconds": S, "pid": PID, "end": UNIX_TIME}`` to PATH (processes of a sweep append to the same
file); without it, :func:`stage` costs one dictionary lookup. Times are exclusive: a block's time
excludes the stages timed inside it (evaluation excludes the filtering it calls)."""

from __future__ import annotations

import json
import os
import time
from collections.abc import Iterator
from contextlib import contextmanager

_STACK: list[float] = []  # per open stage: the time its nested stages took


@contextmanager
def stage(name: str) -> Iterator[None]:
    path = os.environ.get("KKL_PROFILE")
    if not path:
        yield
        return
    start = time.perf_counter()
    _STACK.append(0.0)
    try:
        yield
    finally:
        total = time.perf_counter() - start
        nested = _STACK.pop()
        if _STACK:
            _STACK[-1] += total
        with open(path, "a") as fh:
            fh.write(json.dumps({"stage": name, "seconds": total - nested, "pid": os.getpid(),
                                 "end": time.time()}) + "\n")


def read(path: str) -> dict[str, float]:
    """Seconds per stage, summed over the processes that wrote ``path``."""
    out: dict[str, float] = {}
    with open(path) as fh:
        for line in fh:
            if line.strip():
                rec = json.loads(line)
                out[rec["stage"]] = out.get(rec["stage"], 0.0) + rec["seconds"]
    return out
