"""``python benchmarks/perf.py``: side-by-side timings in one process, printed as ratios and
written to ``results/perf.csv`` (machines are shared and noisy: read the ratios, not the seconds).
With ``--reference DIR`` (a checkout of another version, first on the path of every process it
starts) the 35-run sweep of both, and a fixed
slice of the paper, designs and inputs studies (:data:`STUDY_SLICES`), are timed alternately.

1. Training a 35-network sweep (7 gammas x 5 seeds): one stack versus one network at a time
   (this suite's loop with K = 1), and versus a per-network model in the style of the authors'
   PyTorch layers (a module per sandwich layer, ``torch.inverse`` in the Cayley transform).
2. LipSDP: this suite's path (the LMI from blocks, compiled once, CVXOPT, verified) versus a
   plain element-wise cvxpy formulation compiled for every network; 2 x 64 by CVXOPT and by the
   structured barrier method; 2 x 256.
3. Data generation, cold versus from the trajectory cache; 4. one ``bench.run``; 5. peak memory;
6. the 35-run sweep end to end with its stage profile (and again without lip_exact), against the
   authors'-style training alone;
7. ``bench.studies.paper`` on a fixed part of its experiments (Adam only), from an empty work directory;
8. appending a row to a table of 10 000 rows against one of 100;
9. (``--only steps``, not in the CSV) one training step per method and stack size; (``--only
   profile``, not in the CSV) one step of a stack of 35 per design under ``torch.profiler``:
   operator calls, counted flops and their share of the step; (``--only compile`` and in the
   full run) ``train.compile=on`` against the eager step per design, at the sweep's and at the
   paper's batch-1 sizes;
10. batching the simulation and the networks' estimates, measured against the suite's way;
11. a run's source hash without and with the digest cache;
12. Hydra's own cost per job (compose and ``run_job``, a task that does nothing) on a config of one
    key and on the suite's under Hydra's basic sweeper; the batched launcher's full composition
    against its composition once per group selection; what Hydra alone takes of each study's jobs
    on two processes;
13. (``--only stacking`` and in the full run) the inputs study's own training: the input gains
    Psi of 8 data sets in one stack against one at a time, and HyperKKL's LSTM encoder for 8
    decoders as 8 ``torch.nn.LSTM`` calls, as one block-diagonal ``torch.nn.LSTM`` and as a
    written-out stacked LSTM (a forward and backward pass at the decoder's sizes).
"""

from __future__ import annotations

import argparse
import csv
import math
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
import torch

if TYPE_CHECKING:
    from systems.base import System

ROOT = Path(__file__).resolve().parent.parent
ROWS: list[dict] = []


def record(bench: str, variant: str, seconds: float, ratio: float | None = None, note: str = "") -> None:
    ROWS.append({"benchmark": bench, "variant": variant, "seconds": round(seconds, 5),
                 "ratio": None if ratio is None else round(ratio, 3), "note": note})
    r = f"  ratio {ratio:.2f}x" if ratio is not None else ""
    print(f"{bench:>10} | {variant:<44} {seconds:9.4f} s{r}  {note}")


class AuthorStyleSandwich(torch.nn.Module):
    """A sandwich layer as the authors' PyTorch code writes it (one module per layer, one network
    per model, the Cayley transform with torch.inverse)."""

    def __init__(self, cin: int, cout: int, output: bool = False) -> None:
        super().__init__()
        self.W = torch.nn.Parameter(torch.randn(cin + cout, cout, dtype=torch.float64) * 0.3)
        self.b = torch.nn.Parameter(torch.zeros(cout, dtype=torch.float64))
        self.psi = torch.nn.Parameter(torch.zeros(cout, dtype=torch.float64))
        self.cout, self.output = cout, output

    def forward(self, h: torch.Tensor) -> torch.Tensor:
        X, Y = self.W[: self.cout], self.W[self.cout:]
        Z = X - X.T + Y.T @ Y
        iIpZ = torch.inverse(torch.eye(self.cout, dtype=torch.float64) + Z)
        A = iIpZ @ (torch.eye(self.cout, dtype=torch.float64) - Z)
        B = -2 * Y @ iIpZ
        if self.output:
            return h @ B + self.b
        psi = torch.exp(self.psi)
        u = math.sqrt(2) * (h @ B) / psi + self.b
        return math.sqrt(2) * (torch.relu(u) * psi) @ A.T


def _author_train(z: torch.Tensor, x: torch.Tensor, epochs: int, batch: int, gamma: float) -> None:
    net = torch.nn.Sequential(AuthorStyleSandwich(4, 8), AuthorStyleSandwich(8, 8),
                              AuthorStyleSandwich(8, 3, output=True))
    opt = torch.optim.Adam(net.parameters(), lr=1e-2)
    g = math.sqrt(gamma)
    for _ in range(epochs):
        perm = torch.randperm(len(z))
        for i in range(0, len(z), batch):
            idx = perm[i:i + batch]
            loss = ((g * net(g * z[idx]) - x[idx]) ** 2).sum(-1).mean()
            opt.zero_grad()
            loss.backward()
            opt.step()


def bench_training(epochs: int) -> None:
    from bench.config.registry import get_system
    from bench.data.datasets import DataConfig, make_dataset
    from bench.data.kkl import KKLFilter
    from bench.training.train import TrainConfig
    from methods.base import fit_together
    from methods.wm import WMObserver

    torch.set_num_threads(1)
    system = get_system("lorenz")
    kkl = KKLFilter.from_config(system.kkl_A, system.kkl_B, 0.01)
    cfg = DataConfig(t_end=100, burn_in=20, n_test=1, t_test=30).for_system(system)
    data = [make_dataset(system, kkl, cfg, 0.0, 0.0, seed) for seed in range(5)]
    gammas = [1, 3, 10, 30, 100, 300, 1000]
    train = TrainConfig(epochs=epochs)
    members = [(g, s) for g in gammas for s in range(5)]

    def observers():
        return [WMObserver(system, kkl, s, [8, 8], train, gamma=g) for g, s in members]

    warm = TrainConfig(epochs=1)  # warm both paths up (allocator, first-call costs) before timing
    fit_together([WMObserver(system, kkl, s, [8, 8], warm, gamma=g) for g, s in members],
                 [data[s] for _, s in members], progress=False)
    fit_together([WMObserver(system, kkl, 0, [8, 8], warm, gamma=10.0)], [data[0]], progress=False)
    z = torch.as_tensor(data[0].z_train)
    x = torch.as_tensor(data[0].x_train)
    n_author = 3
    stacked = alone = author = math.inf
    for _ in range(2):  # interleaved repeats, the fastest of each kept (a shared, noisy machine)
        t0 = time.perf_counter()
        fit_together(observers(), [data[s] for _, s in members], progress=False)
        stacked = min(stacked, time.perf_counter() - t0)
        t0 = time.perf_counter()
        for obs, (_, s) in zip(observers(), members):
            fit_together([obs], [data[s]], progress=False)
        alone = min(alone, time.perf_counter() - t0)
        t0 = time.perf_counter()
        for g, _ in members[:n_author]:
            _author_train(z, x, epochs, train.batch_size, g)
        author = min(author, (time.perf_counter() - t0) / n_author * len(members))
    steps = epochs * math.ceil(len(z) / train.batch_size)
    note = f"{len(members)} wm networks, {epochs} epochs of {len(z)} samples, batch {train.batch_size}"
    record("train", "one stack of 35 (per network)", stacked / len(members), None,
           f"{note}; {1e3 * stacked / steps:.2f} ms per step of the stack")
    record("train", "one at a time, authors' style layers (per net)", author / len(members),
           author / stacked, f"ratio = one-at-a-time / stacked; {1e3 * author / len(members) / steps:.2f} "
           f"ms per step; extrapolated from {n_author} networks")
    record("train", "one at a time, this suite's loop (per network)", alone / len(members),
           alone / stacked, f"{1e3 * alone / len(members) / steps:.2f} ms per step (K = 1: the same "
           "hand-written step, fused Adam)")


def bench_steps(sizes: tuple[int, ...] = (18, 70), steps: int = 400) -> None:
    """One training step of a stack (batch 64, the paper's 4 -> 8 -> 8 -> 3 widths), per method
    and stack size: wm, mlp, pon with its gradient written out and pon by autograd through the
    SVD; and the loss of a stack of 70 as one sum against the sum over the inner axis first."""
    from bench.training.relu_net import mean_square
    from methods.lbdn import WangManchesterStack
    from methods.mlp_stack import MLPStack
    from methods.pon import ProductOfNorms

    torch.set_num_threads(1)
    f64 = torch.float64

    def step_ms(net, regularizer, K: int) -> float:  # noqa: ANN001
        gen = torch.Generator().manual_seed(0)
        for k in range(K):
            net.init_member(k, gen, torch.zeros(3, dtype=f64))
        step = torch.optim.Adam(net.parameters(), lr=1e-3, fused=True).step
        z, x = torch.randn(K, 64, 4, generator=gen, dtype=f64), torch.randn(K, 64, 3, generator=gen, dtype=f64)
        for _ in range(20):
            net.loss_and_grads(z, x, regularizer)
            step()
        t0 = time.perf_counter()
        for _ in range(steps):
            net.loss_and_grads(z, x, regularizer)
            step()
        return (time.perf_counter() - t0) / steps

    for K in sizes:
        lam = torch.full((K,), 1e-3, dtype=f64)
        wm = step_ms(WangManchesterStack(4, [8, 8], 3, torch.ones(K, dtype=f64)), None, K)
        record("step", f"wm, a stack of {K}", wm, None, f"{1e3 * wm:.2f} ms a step, {1e6 * wm / K:.1f} us per network")
        for name, reg in (("mlp", None), ("pon, gradient written out", ProductOfNorms(lam)),
                          ("pon, by autograd (SVD)", ProductOfNorms(lam).__call__)):
            t = step_ms(MLPStack([4, 8, 8, 3], K), reg, K)
            record("step", f"{name}, a stack of {K}", t, t / wm, f"{1e3 * t:.2f} ms a step; ratio = this / wm's step")
    r = torch.randn(70, 64, 3, dtype=f64)
    times = {}
    for name, fn in (("inner axis first", lambda: r.pow(2).sum(-1).mean(-1)), ("one sum", lambda: mean_square(r))):
        for _ in range(50):
            fn()
        t0 = time.perf_counter()
        for _ in range(2000):
            fn()
        times[name] = (time.perf_counter() - t0) / 2000
    record("step", "the loss of a stack of 70, one sum", times["one sum"], times["inner axis first"] / times["one sum"],
           f"{1e6 * times['one sum']:.0f} us; ratio = the sum over the inner axis first "
           f"({1e6 * times['inner axis first']:.0f} us) / one sum")


def bench_profile(K: int = 35, steps: int = 50) -> None:
    """One training step of a stack of ``K`` (the 35-run sweep's size; batch 64, the paper's
    widths), per design, under ``torch.profiler``: the operator calls per step, the floating-point
    work the profiler counts (matrix products), and the share of the step that work would take at
    this process's own large-matrix throughput (a 512 x 512 float64 product); the rest is what
    every call costs beyond its arithmetic (dispatch, allocation, small-kernel overhead)."""
    from torch.profiler import ProfilerActivity, profile

    from bench.config.registry import get_system
    from bench.data.kkl import KKLFilter
    from bench.training.train import TrainConfig
    from methods.aol import AOLObserver
    from methods.mlp import MLPObserver
    from methods.orth import OrthObserver
    from methods.pon import PONObserver
    from methods.sn import SNObserver
    from methods.wm import WMObserver

    torch.set_num_threads(1)
    a = torch.randn(512, 512, dtype=torch.float64)
    for _ in range(3):
        a @ a
    t0 = time.perf_counter()
    for _ in range(20):
        a @ a
    peak = 20 * 2 * 512 ** 3 / (time.perf_counter() - t0)  # flop/s of a large float64 product
    record("profile", "float64 matrix product 512 x 512 (this process's throughput)", 1.0 / peak * 1e9, None,
           f"{peak / 1e9:.1f} GFLOP/s: the yardstick of the arithmetic shares below")
    system = get_system("lorenz")
    kkl = KKLFilter.from_config(system.kkl_A, system.kkl_B, 0.01)
    train = TrainConfig(epochs=1)
    designs = {"wm": (WMObserver, {"gamma": 10.0}), "mlp": (MLPObserver, {}), "pon": (PONObserver, {"weight": 1e-3}),
               "sn": (SNObserver, {"gamma": 10.0}), "orth": (OrthObserver, {"gamma": 10.0}),
               "aol": (AOLObserver, {"gamma": 10.0})}
    for name, (cls, kw) in designs.items():
        members = [cls(system, kkl, s, [8, 8], train, **kw) for s in range(K)]
        stack = cls.build_stack(members)
        gen = torch.Generator().manual_seed(0)
        for k, m in enumerate(members):
            m.init_member(stack, k, gen, torch.zeros(3, dtype=torch.float64))
        regularizer = cls.regularizer(members)
        opt = torch.optim.Adam(stack.parameters(), lr=1e-3, fused=True)
        z = torch.randn(K, 64, 4, generator=gen, dtype=torch.float64)
        x = torch.randn(K, 64, 3, generator=gen, dtype=torch.float64)

        def step(stack=stack, z=z, x=x, regularizer=regularizer, opt=opt) -> None:  # noqa: ANN001
            stack.loss_and_grads(z, x, regularizer)
            opt.step()

        for _ in range(20):
            step()
        t0 = time.perf_counter()
        for _ in range(steps):
            step()
        per_step = (time.perf_counter() - t0) / steps
        with profile(activities=[ProfilerActivity.CPU], with_flops=True) as prof:
            for _ in range(steps):
                step()
        events = [e for e in prof.key_averages() if e.key.startswith("aten::")]
        calls = sum(e.count for e in events if e.self_cpu_time_total > 0) / steps
        flops = sum(e.flops or 0 for e in events) / steps
        top = sorted(events, key=lambda e: -e.self_cpu_time_total)[:3]
        total = sum(e.self_cpu_time_total for e in events) or 1.0
        share = ", ".join(f"{e.key[6:]} {100 * e.self_cpu_time_total / total:.0f} %" for e in top)
        record("profile", f"{name}, one step of a stack of {K}", per_step, None,
               f"{calls:.0f} operator calls a step ({1e6 * per_step / calls:.1f} us each on average); "
               f"{flops / 1e6:.2f} MFLOP counted, {100 * flops / peak / per_step:.1f} % of the step at the "
               f"throughput above; most time in {share}")


def _route_in_process(kind: str, code: Path, steps: int = 300, K: int = 35, B: int = 64) -> float:
    """:func:`route_step_seconds` in a process of its own with ``code`` first on its path (NaN
    if it failed)."""
    import os

    out = subprocess.run([sys.executable, str(Path(__file__)), "--route", kind, "--route-size", str(K), str(B),
                          str(steps)], capture_output=True, text=True, env={**os.environ, "PYTHONPATH": str(code)})
    return float(out.stdout.strip().splitlines()[-1]) if out.returncode == 0 else math.nan


def bench_reference_step(reference: Path, rounds: int = 5, K: int = 35, B: int = 64, steps: int = 300) -> None:
    """The stacked wm step of the 35-run sweep (a stack of 35, batch 64, Adam) per network, this
    code's eager step against ``reference``'s: the eager route of :func:`route_step_seconds`,
    in a process of its own with each checkout first on its path, alternated ``rounds`` times
    (the fastest of 5 repeats each time; medians)."""
    import statistics

    times: dict[str, list[float]] = {"this": [], "reference": []}
    for _ in range(rounds):
        for name, code in (("reference", reference), ("this", ROOT)):
            times[name].append(_route_in_process("eager", code, steps, K, B))
    this, ref = statistics.median(times["this"]), statistics.median(times["reference"])
    record("reference", f"wm step per network (stack of {K}, batch {B}), {reference.name}", ref / K, None,
           f"{1e3 * ref:.3f} ms a step of the stack; median of {rounds}")
    record("reference", f"wm step per network (stack of {K}, batch {B}), this code", this / K, this / ref,
           f"{1e3 * this:.3f} ms a step of the stack; median of {rounds}, alternated; ratio = this / the reference")


def bench_compile(rounds: int = 5, steps: int = 300) -> None:
    """``train.compile=on`` against the eager step, one thread: per design (wm, mlp, pon, sn),
    the sweep's step (a stack of 35, batch 64, Adam) and the paper's batch-1 SGD step (a stack of
    53, fig2_sgd1's), alternated ``rounds`` times, medians; and what compiling costs (the first
    two steps, which compile the full and the shorter last batch's shapes alike)."""
    import statistics

    from bench.training import compiled
    from methods.lbdn import WangManchesterStack
    from methods.mlp_stack import MLPStack
    from methods.normalized_stack import NormalizedStack
    from methods.pon import ProductOfNorms
    from methods.sn import spectral_normalize

    torch.set_num_threads(1)
    if not compiled.usable():
        record("compile", "torch.compile is not available here", math.nan, None, "no C++ compiler or platform support")
        return
    f64 = torch.float64

    def build(design: str, K: int):  # noqa: ANN202
        gammas = torch.logspace(0, 3, K, dtype=f64)
        if design == "wm":
            net, reg = WangManchesterStack(4, [8, 8], 3, gammas), None
        elif design == "sn":
            net, reg = NormalizedStack([4, 8, 8, 3], gammas, spectral_normalize, "even"), None
        else:
            net = MLPStack([4, 8, 8, 3], K)
            reg = ProductOfNorms(torch.full((K,), 1e-3, dtype=f64)) if design == "pon" else None
        gen = torch.Generator().manual_seed(0)
        for k in range(K):
            net.init_member(k, gen, torch.zeros(3, dtype=f64))
        return net, reg, gen

    for design in ("wm", "mlp", "pon", "sn"):
        for K, B, optimizer in ((35, 64, torch.optim.Adam), (53, 1, torch.optim.SGD)):
            runs = {}
            first = 0.0
            for mode in ("eager", "compiled"):
                net, reg, gen = build(design, K)
                net.compile_step = mode == "compiled"
                opt = optimizer(net.parameters(), lr=1e-3, fused=True)
                z, x = torch.randn(K, B, 4, generator=gen, dtype=f64), torch.randn(K, B, 3, generator=gen, dtype=f64)

                def step(net=net, reg=reg, opt=opt, z=z, x=x) -> None:  # noqa: ANN001
                    net.loss_and_grads(z, x, reg)
                    opt.step()

                t0 = time.perf_counter()
                step()
                if mode == "compiled":
                    first = time.perf_counter() - t0
                for _ in range(20):
                    step()
                runs[mode] = step
            times: dict[str, list[float]] = {"eager": [], "compiled": []}
            for _ in range(rounds):
                for mode, step in runs.items():
                    t0 = time.perf_counter()
                    for _ in range(steps):
                        step()
                    times[mode].append((time.perf_counter() - t0) / steps)
            e, c = statistics.median(times["eager"]), statistics.median(times["compiled"])
            what = f"{design}, a stack of {K}, batch {B}, {optimizer.__name__}"
            record("compile", f"{what}, eager (per network)", e / K, None, f"{1e3 * e:.3f} ms a step of the stack")
            record("compile", f"{what}, compiled (per network)", c / K, c / e,
                   f"{1e3 * c:.3f} ms a step; ratio = compiled / eager, median of {rounds}, alternated; "
                   f"compiling took {first:.1f} s")


ROUTES = ["eager", "default options", "C++ wrapper (train.compile=on)", "max-autotune-no-cudagraphs",
          "adam in the graph"]


def route_step_seconds(kind: str, steps: int = 300, K: int = 35, B: int = 64) -> float:
    """One route to a wm step (a stack of 35, batch 64, Adam; :data:`ROUTES`): the fastest of 5
    timings of ``steps`` steps, after a warm-up that compiles. Run in a process of its own
    (``--route KIND``), so that no route's compiled code or caches are beside another's; the
    eager route uses only what every checkout has (``--reference``'s step is the same route)."""
    from methods.lbdn import WangManchesterStack

    torch.set_num_threads(1)
    f64 = torch.float64
    gen = torch.Generator().manual_seed(1)
    z, x = torch.randn(K, B, 4, generator=gen, dtype=f64), torch.randn(K, B, 3, generator=gen, dtype=f64)
    b1, b2, eps, lr = 0.9, 0.999, 1e-8, 1e-3
    g = torch.Generator().manual_seed(0)
    stack = WangManchesterStack(4, [8, 8], 3, torch.logspace(0, 3, K, dtype=f64))
    for k in range(K):
        stack.init_member(k, g, torch.zeros(3, dtype=f64))
    if kind == "eager":
        opt = torch.optim.Adam(stack.parameters(), lr=lr, fused=True)

        def step() -> None:
            stack.loss_and_grads(z, x, None)
            opt.step()
        return _fastest(step, steps)
    from methods.lbdn import written_step

    X, Y, s, b = stack._lists()
    params, sg = [*X, *Y, *s, *b], stack.gamma.sqrt()

    def with_adam(sg, X, Y, s, b, z, x, ms, vs, t):  # noqa: ANN001, ANN202 - Adam (Kingma & Ba) in the graph
        loss, *grads = written_step(sg, X, Y, s, b, z, x)
        bc1, bc2 = 1 - b1 ** t, 1 - b2 ** t
        for p, gr, m, v in zip([*X, *Y, *s, *b], [gr for gs in grads for gr in gs], ms, vs):
            m.lerp_(gr, 1 - b1)
            v.mul_(b2).addcmul_(gr, gr, value=1 - b2)
            p.sub_(m / (v.sqrt() / bc2.sqrt()).add_(eps) * (lr / bc1))
        return loss

    if kind == "adam in the graph":
        fn = torch.compile(with_adam, fullgraph=True, dynamic=False, options={"cpp_wrapper": True})
        ms, vs = [torch.zeros_like(p) for p in params], [torch.zeros_like(p) for p in params]
        count = [0]

        def step() -> None:
            count[0] += 1
            with torch.no_grad():
                fn(sg, X, Y, s, b, z, x, ms, vs, torch.tensor(float(count[0]), dtype=f64))
    else:
        options = {"default options": {}, "C++ wrapper (train.compile=on)": {"options": {"cpp_wrapper": True}},
                   "max-autotune-no-cudagraphs": {"mode": "max-autotune-no-cudagraphs"}}[kind]
        fn = torch.compile(written_step, fullgraph=True, dynamic=False, **options)
        opt = torch.optim.Adam(stack.parameters(), lr=lr, fused=True)

        def step() -> None:
            with torch.no_grad():
                _, *grads = fn(sg, X, Y, s, b, z, x)
            for p, gr in zip(params, [gr for gs in grads for gr in gs]):
                p.grad = gr.contiguous()
            opt.step()
    return _fastest(step, steps)


def _fastest(step, steps: int) -> float:  # noqa: ANN001 - a step callable
    """Seconds per call of ``step``: the fastest of 5 timings of ``steps`` calls, after 30 that warm up."""
    for _ in range(30):
        step()
    best = math.inf
    for _ in range(5):
        t0 = time.perf_counter()
        for _ in range(steps):
            step()
        best = min(best, (time.perf_counter() - t0) / steps)
    return best


def bench_compile_routes(rounds: int = 3) -> None:
    """The public routes to a compiled wm step (:data:`ROUTES`: ``torch.compile`` with its default
    options, with the C++ wrapper that ``train.compile=on`` uses, ``max-autotune-no-cudagraphs``,
    and the C++ wrapper with Adam's update written inside the compiled graph), each in a process
    of its own, alternated ``rounds`` times (medians), against the eager step; and how far
    torch's own Adam step, compiled, drifts from the eager fused one in 50 steps (why the
    optimizer stays eager)."""
    import statistics

    from bench.training import compiled

    torch.set_num_threads(1)
    if not compiled.usable():
        return
    times: dict[str, list[float]] = {k: [] for k in ROUTES}
    for _ in range(rounds):
        for kind in ROUTES:
            times[kind].append(_route_in_process(kind, ROOT))
    eager = statistics.median(times["eager"])
    for kind in ROUTES[1:]:
        t = statistics.median(times[kind])
        record("compile", f"wm step, torch.compile: {kind}", t, t / eager,
               f"{1e3 * t:.3f} ms a step of 35 (eager {1e3 * eager:.3f} ms); ratio = this / eager, median of {rounds}, "
               "each route in its own process")
    f64 = torch.float64
    gen = torch.Generator().manual_seed(2)
    ps1 = [torch.nn.Parameter(torch.randn(35, 8, 8, generator=gen, dtype=f64)) for _ in range(3)]
    ps2 = [torch.nn.Parameter(p.detach().clone()) for p in ps1]
    fused, other = torch.optim.Adam(ps1, lr=1e-2, fused=True), torch.optim.Adam(ps2, lr=1e-2, foreach=True)
    compiled_step = torch.compile(other.step)
    for _ in range(50):
        grads = [torch.randn(35, 8, 8, generator=gen, dtype=f64) for _ in range(3)]
        for p, q, gr in zip(ps1, ps2, grads):
            p.grad, q.grad = gr.clone(), gr.clone()
        fused.step()
        compiled_step()
    drift = max(float((p - q).detach().abs().max()) for p, q in zip(ps1, ps2))
    record("compile", "torch's Adam step compiled against the eager fused one", drift, None,
           f"the largest weight difference after 50 steps at lr 1e-2: {drift:.2g} (seconds column: that difference)")


def _elementwise_lipsdp(weights) -> float:  # noqa: ANN001
    """LipSDP-Neuron written entry by entry (the plain formulation), compiled for every net."""
    import cvxpy as cp

    W0, W1, W2 = (W for W, _ in weights)
    n0, n1, n2 = W0.shape[1], W0.shape[0], W1.shape[0]
    n = n0 + n1 + n2
    lam1, lam2, rho = cp.Variable(n1), cp.Variable(n2), cp.Variable()
    G = W2.T @ W2
    entries = [[0 for _ in range(n)] for _ in range(n)]
    for i in range(n0):
        entries[i][i] = -rho
    for a in range(n1):
        for j in range(n0):
            entries[n0 + a][j] = lam1[a] * W0[a, j]
            entries[j][n0 + a] = lam1[a] * W0[a, j]
        entries[n0 + a][n0 + a] = -2 * lam1[a]
    for a in range(n2):
        for j in range(n1):
            entries[n0 + n1 + a][n0 + j] = lam2[a] * W1[a, j]
            entries[n0 + j][n0 + n1 + a] = lam2[a] * W1[a, j]
        for c in range(n2):
            entries[n0 + n1 + a][n0 + n1 + c] = entries[n0 + n1 + a][n0 + n1 + c] + G[a, c]
        entries[n0 + n1 + a][n0 + n1 + a] = entries[n0 + n1 + a][n0 + n1 + a] - 2 * lam2[a]
    M = cp.bmat([[cp.reshape(e, (1, 1), order="F") if not isinstance(e, (int, float)) else
                  np.array([[float(e)]]) for e in row] for row in entries])
    prob = cp.Problem(cp.Minimize(rho), [lam1 >= 0, lam2 >= 0, -(M + M.T) / 2 >> 0])
    prob.solve(solver="CVXOPT")
    return float(np.sqrt(prob.value))


def bench_lipsdp() -> None:
    from threadpoolctl import threadpool_limits

    from bench.certificates.lipsdp import _normalized, lipsdp_upper_bound, solve_lipsdp, verified_sqrt_rho

    rng = np.random.default_rng(0)

    def net(w: int, depth: int = 2):
        ws = [4] + [w] * depth + [3]
        return [(rng.standard_normal((o, i)) / np.sqrt(i), rng.standard_normal(o)) for i, o in zip(ws[:-1], ws[1:])]

    with threadpool_limits(1):
        nets = [net(8) for _ in range(6)]
        lipsdp_upper_bound(nets[0])  # compile once
        t0 = time.perf_counter()
        ours = [lipsdp_upper_bound(n)[0] for n in nets[1:]]
        fast = (time.perf_counter() - t0) / 5
        t0 = time.perf_counter()
        plain = [_elementwise_lipsdp(n) for n in nets[1:3]]
        slow = (time.perf_counter() - t0) / 2
        agree = max(abs(a - b) / b for a, b in zip(ours[:2], plain))
        record("lipsdp", "2x8, this suite (compiled once, verified)", fast, None, "per network")
        record("lipsdp", "2x8, element-wise cvxpy, compiled per network", slow, slow / fast,
               f"values agree to {agree:.1e} (relative)")
        n64 = net(64)
        Ws, scale = _normalized(n64)
        t0 = time.perf_counter()
        lams, _ = solve_lipsdp(Ws)
        ref = verified_sqrt_rho(Ws, lams) * scale
        t_cvx = time.perf_counter() - t0
        t0 = time.perf_counter()
        val, how, _ = lipsdp_upper_bound(n64)
        t_bar = time.perf_counter() - t0
        record("lipsdp", "2x64, cvxpy/CVXOPT", t_cvx, None, f"value {ref:.6g}")
        record("lipsdp", f"2x64, this suite ({how})", t_bar, t_cvx / t_bar,
               f"value {val:.6g}, {100 * (val - ref) / ref:+.2e} % from the CVXOPT optimum")
        n256 = net(256)
        t0 = time.perf_counter()
        val, how, _ = lipsdp_upper_bound(n256)
        record("lipsdp", f"2x256, this suite ({how})", time.perf_counter() - t0, None,
               f"value {val:.6g}, peak RSS {resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024:.0f} MiB")


def bench_data() -> None:
    from bench.config.registry import get_system
    from bench.data import simulate
    from bench.data.datasets import DataConfig, make_dataset
    from bench.data.kkl import KKLFilter

    system = get_system("lorenz")
    kkl = KKLFilter.from_config(system.kkl_A, system.kkl_B, 0.01)
    simulate._MEMORY.clear()
    simulate.CACHE_DIR = None
    t0 = time.perf_counter()
    make_dataset(system, kkl, DataConfig().for_system(system), 1.0, 1.0, 123)
    cold = time.perf_counter() - t0
    t0 = time.perf_counter()
    make_dataset(system, kkl, DataConfig().for_system(system), 5.0, 0.3, 123)
    warm = time.perf_counter() - t0
    record("data", "paper data set, cold (t in [0, 500] + 5 test runs)", cold)
    record("data", "same seed, other noise (trajectories cached)", warm, cold / warm)


# Starts ARGV from a small process and prints its peak RSS (kB): a child's peak counts the memory
# of the process it was forked from, so measured from this one it would be at least this one's.
_PEAK_OF = """import os, sys
pid = os.fork()
if pid == 0:
    os.execv(sys.executable, [sys.executable, *sys.argv[1:]])
_, status, usage = os.wait4(pid, 0)
print(usage.ru_maxrss)
sys.exit(os.waitstatus_to_exitcode(status))
"""


def bench_run() -> None:
    """One ``python -m bench.run``: its wall time and its own peak memory."""
    with tempfile.TemporaryDirectory() as tmp:
        t0 = time.perf_counter()
        out = subprocess.run([sys.executable, "-c", _PEAK_OF, "-m", "bench.run", f"results_dir={tmp}",
                              f"hydra.run.dir={tmp}/run"], cwd=ROOT, capture_output=True, text=True)
        wall = time.perf_counter() - t0
    peak = int(out.stdout.split()[-1]) / 1024 if out.stdout.split() else math.nan
    status = "ok" if out.returncode == 0 else f"exit {out.returncode}"
    record("run", "python -m bench.run (paper default, wm gamma=10)", wall, None,
           f"{status}; peak RSS of the run {peak:.0f} MiB")


SWEEP = ["gamma=1,3,10,30,100,300,1000", "seed=0,1,2,3,4"]


def bench_sweep(author_epochs: int = 300) -> None:
    """The 35-run sweep (the paper's data and epochs) end to end from an empty results folder,
    with a stage profile (``bench.stages``: seconds summed over the sweep's processes), against
    the training alone of the same 35 networks one at a time in the authors'-style loop."""
    import os

    from bench.stages import read

    with tempfile.TemporaryDirectory() as tmp:
        profile = Path(tmp) / "stages.jsonl"
        t0 = time.perf_counter()
        out = subprocess.run([sys.executable, "-m", "bench.run", "-m", "hydra/launcher=batched", *SWEEP,
                              f"results_dir={tmp}/res", f"hydra.sweep.dir={tmp}/sweep"], cwd=ROOT,
                             capture_output=True, text=True, env={**os.environ, "KKL_PROFILE": str(profile)})
        wall = time.perf_counter() - t0
        stages = read(str(profile)) if profile.exists() else {}
        exact = _exact_times(Path(tmp) / "res" / "runs.csv")
        t0 = time.perf_counter()
        subprocess.run([sys.executable, "-c", "import bench.commands.run, bench.pipeline.execute, bench.sweep.batched, methods.wm"],
                       cwd=ROOT, check=True)
        start = time.perf_counter() - t0
    status = "ok" if out.returncode == 0 else f"exit {out.returncode}"
    with tempfile.TemporaryDirectory() as tmp:  # the same sweep without lip_exact (off by choice)
        t0 = time.perf_counter()
        plain = subprocess.run([sys.executable, "-m", "bench.run", "-m", "hydra/launcher=batched", *SWEEP,
                                "lipschitz.exact=false", f"results_dir={tmp}/res", f"hydra.sweep.dir={tmp}/sweep"],
                               cwd=ROOT, capture_output=True, text=True)
        wall_plain = time.perf_counter() - t0
    # The reference: the authors'-style training of the same 35 networks, one at a time (timed
    # on 2 of them at the paper's epochs and extrapolated), on the paper's data of seed 0.
    from hydra import compose, initialize_config_dir

    from bench.commands.run import CONF_DIR
    from bench.config.spec import resolve
    from bench.pipeline.data import dataset_for

    with initialize_config_dir(config_dir=str(CONF_DIR), version_base="1.3"), tempfile.TemporaryDirectory() as tmp:
        spec = resolve(compose(config_name="config", overrides=[f"results_dir={tmp}"]))
        data = dataset_for(spec)
    z, x = torch.as_tensor(data.z_train), torch.as_tensor(data.x_train)
    n_author = 2
    t0 = time.perf_counter()
    for g in (1.0, 1000.0)[:n_author]:
        _author_train(z, x, author_epochs, 64, g)
    author = (time.perf_counter() - t0) / n_author * 35
    record("sweep", "35-run sweep end to end (batched launcher)", wall, author / wall,
           f"{status}; ratio = the authors'-style training alone of the 35 networks one at a time "
           f"({author:.0f} s, extrapolated from {n_author}) / this sweep's wall time")
    record("sweep", "the same, lipschitz.exact=false", wall_plain, author / wall_plain,
           f"{'ok' if plain.returncode == 0 else f'exit {plain.returncode}'}; the certificates of the "
           "sweep without the exact constant")
    record("sweep", "process start (imports)", start, None, "one python -c 'import bench.commands.run, ...'")
    if exact is not None:
        record("lip_exact", "2x8 networks of the sweep, median per network", float(exact.median()), None,
               f"max {exact.max():.2f} s over {len(exact)} networks (wm, the paper's data and epochs, "
               "gamma 1-1000, 5 seeds); the exact constant by linear regions")
    total = sum(stages.values())
    for name, seconds in sorted(stages.items(), key=lambda kv: -kv[1]):
        record("stage", name, seconds, None, f"{100 * seconds / total:.0f} % of {total:.1f} s summed over "
               "the sweep's processes (exclusive times)")


def stacked_simulation(system: System, x0: np.ndarray, t: np.ndarray) -> np.ndarray:
    """The trajectories from ``x0 (batch, n)`` on ``t`` as one stacked ODE (``f`` vectorized over
    the stack; bench.data.simulate's LSODA at its tolerances): ``(batch, len(t), n)``. One step size
    serves the whole stack, so a trajectory depends on its batch (what the suite avoids)."""
    from scipy.integrate import odeint

    import bench.data.simulate as sim

    shape = x0.shape

    def rhs(x: np.ndarray, _t: float) -> np.ndarray:
        return system.f(x.reshape(shape)).ravel()

    x = odeint(rhs, x0.ravel(), t, rtol=sim.RTOL, atol=sim.ATOL, mxstep=sim.MAX_STEPS)
    return x.reshape(len(t), *shape).transpose(1, 0, 2)


def short_horizon_error(a: np.ndarray, b: np.ndarray, dt: float, horizon: float = 1.0) -> float:
    """max |a - b| over the first ``horizon`` time units (about one Lyapunov time of the scaled
    Lorenz system, before chaotic divergence) of trajectories ``(batch, T, n)``."""
    k = int(round(horizon / dt)) + 1
    return float(np.max(np.abs(a[:, :k] - b[:, :k])))


def attractor_difference(a: np.ndarray, b: np.ndarray, after: np.ndarray) -> float:
    """How far the attractor's statistics of ``a`` are from ``b``'s (the reference), per trajectory
    and state over the samples ``after`` (the burn-in left out): the largest of |mean_a - mean_b|
    / std_b and |std_a / std_b - 1|."""
    x, ref = a[:, after], b[:, after]
    return float(max(np.max(np.abs(x.mean(1) - ref.mean(1)) / ref.std(1)), np.max(np.abs(x.std(1) / ref.std(1) - 1))))


def bench_batching() -> None:
    """Two ways to batch a sweep's work, measured against what the suite does:

    - **simulation**: the 35-run sweep's trajectories (5 seeds: 5 training trajectories over
      [0, 500] and 25 test trajectories over [0, 120]) integrated as two stacked ODEs (one LSODA
      solve per horizon, ``f`` vectorized over the stack, the same tolerances) against one solve
      per trajectory (``bench.data.simulate``), with the stacked trajectories' error against the
      suite's: the largest over the first time unit (about one Lyapunov time of the scaled
      Lorenz system) and the attractor's statistics (each state's mean and standard deviation
      after the burn-in);
    - **evaluation**: the estimates of the 7 networks of one seed's data set (one per gamma) on
      its 5 test trajectories, as 7 products per layer against one stacked product per layer."""
    import bench.data.simulate as sim
    from bench.data.datasets import STREAM_TEST_X0, STREAM_TRAIN_X0, stream
    from bench.training.relu_net import numpy_forward
    from systems.lorenz import Lorenz

    system = Lorenz()
    seeds = range(5)
    parts = {"train": (np.vstack([system.sample_x0(stream(s, STREAM_TRAIN_X0), 1) for s in seeds]),
                       sim.time_grid(system.t_end, system.dt)),
             "test": (np.vstack([system.sample_x0(stream(s, STREAM_TEST_X0), system.n_test) for s in seeds]),
                      sim.time_grid(system.t_test, system.dt))}
    alone, stacked, t_alone, t_stacked = {}, {}, 0.0, 0.0
    for name, (x0, t) in parts.items():
        start = time.perf_counter()
        alone[name] = np.stack([sim._integrate(system, x0[i:i + 1], t)[0] for i in range(len(x0))])
        t_alone += time.perf_counter() - start
        start = time.perf_counter()
        stacked[name] = stacked_simulation(system, x0, t)
        t_stacked += time.perf_counter() - start
    short = sum(short_horizon_error(stacked[k], alone[k], system.dt) for k in parts) / 2
    stat = attractor_difference(stacked["train"], alone["train"], parts["train"][1] >= system.burn_in)
    record("batching", "simulation: the sweep's 30 trajectories, one LSODA solve each (the suite)", t_alone)
    record("batching", "simulation: the same as two stacked solves (one per horizon)", t_stacked, t_alone / t_stacked,
           f"ratio = one at a time / stacked; stacked against one at a time: max |dx| {short:.1e} over "
           f"t <= 1, attractor mean and std within {stat:.3f} (in std units) after the burn-in; not adopted")
    rng = np.random.default_rng(0)
    nets = [[(rng.standard_normal((8, 4)), rng.standard_normal(8)), (rng.standard_normal((8, 8)), rng.standard_normal(8)),
             (rng.standard_normal((3, 8)), rng.standard_normal(3))] for _ in range(7)]
    z = rng.standard_normal((system.n_test, len(parts["test"][1]), 4))
    reps = 20
    start = time.perf_counter()
    for _ in range(reps):
        one = [numpy_forward(z, w) for w in nets]
    t_one = (time.perf_counter() - start) / reps
    Ws = [np.stack([w[layer][0] for w in nets]) for layer in range(3)]
    bs = [np.stack([w[layer][1] for w in nets])[:, None, :] for layer in range(3)]
    start = time.perf_counter()
    for _ in range(reps):
        h = z.reshape(1, -1, 4)
        for layer in range(3):
            h = h @ Ws[layer].transpose(0, 2, 1) + bs[layer]
            if layer < 2:
                h = np.maximum(h, 0.0)
    t_all = (time.perf_counter() - start) / reps
    diff = max(float(np.max(np.abs(h[k].reshape(one[k].shape) - one[k]))) for k in range(7))
    record("batching", "evaluation: 7 networks on 5 test trajectories, one at a time (the suite)", t_one)
    record("batching", "evaluation: the same, one stacked product per layer", t_all, t_one / t_all,
           f"ratio = one at a time / stacked; largest difference {diff:.1e}; not adopted")


def bench_identity() -> None:
    """The source hash of a run (its system's, its method's and the pipeline's files), computed
    in a fresh process without the digest cache and again with it (``bench.store.identity``)."""
    import os

    times = {}
    with tempfile.TemporaryDirectory() as tmp:
        env = {**os.environ, "XDG_CACHE_HOME": tmp}
        for name in ("cold", "warm"):
            code = ("import bench.commands.run, methods.wm, systems.lorenz, bench.store.identity as identity, time; "
                    "t = time.perf_counter(); "
                    "identity.source_hash([*identity.class_modules(systems.lorenz.Lorenz), "
                    "*identity.class_modules(methods.wm.WMConfig), *identity.RUN_MODULES]); "
                    "print(time.perf_counter() - t)")
            out = subprocess.run([sys.executable, "-c", code], cwd=ROOT, env=env, capture_output=True, text=True)
            times[name] = float(out.stdout.split()[-1]) if out.returncode == 0 and out.stdout.split() else math.nan
    record("identity", "a run's source hash, no digest cache (a fresh process)", times["cold"])
    record("identity", "the same with the digest cache", times["warm"], times["cold"] / times["warm"],
           "ratio = without / with the cache (~/.cache/kkl-bench/source-digests.json)")


# A fixed part of bench.studies.paper (Adam only, no lip_exact on Fig. 2), timed from an empty work
# directory: its cost, apart from the study's other protocols.
PAPER_CONTENT = ["fig3", "fig1", "fig4", "fig2", "fig2_ref", "fig3_ref"]


def bench_paper() -> None:
    """``python -m bench.paper --only`` :data:`PAPER_CONTENT` from an empty work directory, wall
    time of the command (with its imports), and its own split (``timings.csv``)."""
    import pandas as pd

    with tempfile.TemporaryDirectory() as tmp:
        t0 = time.perf_counter()
        out = subprocess.run([sys.executable, "-m", "bench.paper", "--work-dir", f"{tmp}/work",
                              "--results-dir", f"{tmp}/res", "--only", *PAPER_CONTENT], cwd=ROOT,
                             capture_output=True, text=True)
        wall = time.perf_counter() - t0
        timings = pd.read_csv(f"{tmp}/res/timings.csv") if out.returncode == 0 else None
        rows = len(pd.read_csv(f"{tmp}/res/runs.csv")) if out.returncode == 0 else 0
    status = "ok" if out.returncode == 0 else f"exit {out.returncode}"
    split = ""
    if timings is not None and len(timings):
        split = f"; as it reports itself: {float(timings.seconds.iloc[0]):.1f} s training and jobs"
    record("paper", f"bench.paper --only {' '.join(PAPER_CONTENT)}", wall, None,
           f"{status}; {rows} rows from an empty work directory, tables, figures and REPORT.md "
           f"(Adam only, no lip_exact on Fig. 2){split}")


# A Hydra app whose task does nothing, run as a sweep by Hydra's basic sweeper and launcher: what
# Hydra itself costs a job (compose the job's config, run_job: its directory, .hydra/*.yaml).
# argv: CONFIG_DIR N RESULTS_DIR [suite]; the suite's app registers its structured-config schema.
_NOOP_APP = """
import sys
config_dir, n, out, suite = sys.argv[1], int(sys.argv[2]), sys.argv[3], sys.argv[4:] == ["suite"]
if suite:
    import bench.config  # noqa: F401 - the suite's structured-config schema
import hydra

@hydra.main(config_path=config_dir, config_name="config", version_base="1.3")
def task(cfg):
    return None

key = "seed" if suite else "a"
sys.argv = ["noop", "-m", "hydra/sweeper=basic", "hydra/launcher=basic", f"{key}=range(0,{n})",
            f"hydra.sweep.dir={out}/multirun"] + ([f"results_dir={out}"] if suite else [])
task()
"""

def _noop_sweep_seconds(config_dir: str, n: int, suite: bool) -> float:
    with tempfile.TemporaryDirectory() as tmp:
        t0 = time.perf_counter()
        out = subprocess.run([sys.executable, "-c", _NOOP_APP, config_dir, str(n), tmp, *(["suite"] if suite else [])],
                             cwd=tmp, capture_output=True, text=True)
        if out.returncode != 0:
            raise RuntimeError(f"the no-op sweep failed: {out.stderr.strip().splitlines()[-1:]}")
        return time.perf_counter() - t0


def bench_hydra(n_small: int = 10, n_large: int = 110, rounds: int = 2) -> None:
    """Hydra's cost per job. First a sweep of a no-op task by Hydra's basic sweeper and launcher,
    at two sizes (the difference over the extra jobs: the process start cancels), on a config of
    one key and on the suite's ``conf/``, alternated: that path composes each job twice (the
    basic sweeper's ``validate_batch_is_legal``, then the launcher) and runs it. Then, in this
    process, the batched launcher's path on a slice of the paper's jobs: one full composition a
    job (``load_sweep_config``) against the suite's, once per group selection
    (:class:`bench.sweep.compose.Composer`; a job composed in the launcher and again in its
    worker), each with Hydra's ``run_job`` of a no-op task; then each study's jobs times the
    suite's cost per job over 2 processes, against the study's sweep time
    (``results/*/timings.csv``)."""
    import statistics

    from bench.config.registry import CONF_DIR
    from bench.studies.registry import studies
    from bench.studies.study import read_timings

    with tempfile.TemporaryDirectory() as tmp:
        (Path(tmp) / "config.yaml").write_text(
            "defaults:\n  - _self_\n  - override hydra/job_logging: none\n  - override hydra/hydra_logging: none\na: 0\n")
        per_job: dict[str, list[float]] = {"one key": [], "suite": []}
        for _ in range(rounds):
            for name, config_dir, suite in (("one key", tmp, False), ("suite", str(CONF_DIR), True)):
                small = _noop_sweep_seconds(config_dir, n_small, suite)
                large = _noop_sweep_seconds(config_dir, n_large, suite)
                per_job[name].append((large - small) / (n_large - n_small))
    one, basic = statistics.median(per_job["one key"]), statistics.median(per_job["suite"])
    record("hydra", "a job of a one-key config (Hydra's basic sweeper and launcher, a no-op task)", one, None,
           f"two compositions + run_job per job, from sweeps of {n_small} and {n_large} jobs; median of {rounds}")
    record("hydra", "a job of the suite's config (the same)", basic, basic / one,
           "ratio = the suite's / the one-key config's")
    full, cached, run = _launcher_costs()
    before, after = full + run, 2 * cached + run
    record("hydra", "compose a job in full (load_sweep_config), the paper's jobs", full, None,
           "the batched launcher's composition before it composed once per group selection")
    record("hydra", "compose a job from its group selection's config (Composer)", cached, cached / full,
           "ratio = this / the full composition; the group selections' own compositions included")
    record("hydra", "run_job of a job (its .hydra/ files, a no-op task)", run, None, "the same on both paths")
    record("hydra", "a batched job, one full composition + run_job (before)", before, None, "")
    record("hydra", "a batched job, two cached compositions + run_job (now)", after, after / before,
           "ratio = now / before (the launcher and the worker each compose)")
    for study in (s for s in studies() if s.experiments):  # (the leaderboard's jobs are its tasks')
        n = len(study.jobs(parts=False))
        sweep = read_timings(ROOT / "results" / study.folder).get("sweep")
        floor = n * after / 2
        record("hydra", f"Hydra's part of bench.{study.name}: {n} jobs x the batched cost per job / 2 processes",
               floor, floor / sweep if sweep else None,
               f"ratio = this / the study's sweep ({sweep:.0f} s, results/{study.folder}/timings.csv)" if sweep else "")


def _launcher_costs(every: int = 10, runs: int = 40) -> tuple[float, float, float]:
    """Seconds per job of the paper's jobs (every ``every``-th for the full composition): a full
    composition, a cached one (the bases' compositions spread over all jobs), and ``run_job`` of
    a no-op task (on ``runs`` jobs)."""
    import warnings

    from hydra import initialize_config_dir
    from hydra.core.global_hydra import GlobalHydra
    from hydra.core.utils import run_job, setup_globals
    from hydra.types import HydraContext, RunMode
    from omegaconf import open_dict

    import bench.config.schema  # noqa: F401 - the suite's structured-config schema
    from bench.config.registry import CONF_DIR
    from bench.studies.registry import studies
    from bench.sweep.compose import Composer

    class NoCallbacks:
        def on_job_start(self, **_: object) -> None: ...
        def on_job_end(self, **_: object) -> None: ...

    paper = studies()[0]
    with tempfile.TemporaryDirectory() as tmp, warnings.catch_warnings():
        warnings.simplefilter("ignore")
        jobs = paper.jobs([f"results_dir={tmp}"], parts=False)
        with initialize_config_dir(config_dir=str(CONF_DIR), version_base="1.3", job_name="run"):
            loader = GlobalHydra.instance().config_loader()
            master = loader.load_configuration("config", ["hydra/launcher=batched", f"hydra.sweep.dir={tmp}/sweep",
                                                          f"results_dir={tmp}"], run_mode=RunMode.MULTIRUN)
            t0 = time.perf_counter()
            for job in jobs[::every]:
                loader.load_sweep_config(master, job)
            full = (time.perf_counter() - t0) / len(jobs[::every])
            composer = Composer(loader, master)
            t0 = time.perf_counter()
            configs = [composer.compose(job) for job in jobs]
            cached = (time.perf_counter() - t0) / len(jobs)
            setup_globals()
            context = HydraContext(config_loader=loader, callbacks=NoCallbacks())  # type: ignore[arg-type]
            for i, cfg in enumerate(configs[:runs]):
                with open_dict(cfg):
                    cfg.hydra.job.id, cfg.hydra.job.num = f"run_{i}", i
            t0 = time.perf_counter()
            for cfg in configs[:runs]:
                run_job(hydra_context=context, task_function=lambda _cfg: None, config=cfg,
                        job_dir_key="hydra.sweep.dir", job_subdir_key="hydra.sweep.subdir")
            run = (time.perf_counter() - t0) / runs
    return full, cached, run


def _exact_times(table: Path):  # noqa: ANN202 - a pandas Series or None
    """lip_exact's seconds per network in a sweep's table (None if it has none)."""
    import pandas as pd

    if not table.exists():
        return None
    df = pd.read_csv(table)
    t = df["lip_exact_seconds"].dropna() if "lip_exact_seconds" in df else None
    return t if t is not None and len(t) else None


def bench_table() -> None:
    """Appending a row to a table of 100 rows against one of 10 000 (O(1): one line appended)."""
    from bench.store.results import append_row

    row = {"run_id": "x", "status": "ok", "system": "lorenz", "method": "wm", "gamma": 10.0, "seed": 0,
           "test_rmse": 0.5, "train.lr": 0.01, "data.m": 2000}
    times = {}
    with tempfile.TemporaryDirectory() as tmp:
        for n in (100, 10_000):
            table = Path(tmp) / f"runs{n}.csv"
            append_row(table, {**row, "run_id": "r0"})
            with open(table, "a") as fh:  # fill without timing
                header = table.read_text().splitlines()[0].split(",")
                line = table.read_text().splitlines()[1]
                for i in range(1, n):
                    fh.write(line.replace("r0", f"r{i}", 1) + "\n")
            reps = 50
            t0 = time.perf_counter()
            for i in range(reps):
                append_row(table, {**row, "run_id": f"new{i}"})
            times[n] = (time.perf_counter() - t0) / reps
            assert len(table.read_text().splitlines()) == n + reps + 1 and header
    record("table", "append the 101st row", times[100], None)
    record("table", "append the 10 001st row", times[10_000], times[10_000] / times[100],
           "ratio = 10 001st / 101st (1 = O(1) in the table's size)")


def bench_reference(reference: Path, rounds: int = 5) -> None:
    """The 35-run sweep by this code and by the checkout ``reference`` (another version of the
    suite), alternated ``rounds`` times from empty results folders: each one's median wall time
    and the ratio this / reference."""
    import os
    import statistics

    times: dict[str, list[float]] = {"this": [], "reference": []}
    for _ in range(rounds):
        for name, code in (("reference", reference), ("this", ROOT)):
            with tempfile.TemporaryDirectory() as tmp:
                args = ["-m", "hydra/launcher=batched", *SWEEP, f"results_dir={tmp}/res", f"hydra.sweep.dir={tmp}/sweep"]
                t0 = time.perf_counter()  # the checkout first on the path, of the sweep's workers too
                out = subprocess.run([sys.executable, "-m", "bench.run", *args], cwd=tmp, capture_output=True, text=True,
                                     env={**os.environ, "PYTHONPATH": str(code)})
                times[name].append(time.perf_counter() - t0 if out.returncode == 0 else math.nan)
    this, ref = statistics.median(times["this"]), statistics.median(times["reference"])
    shown = lambda v: ", ".join(f"{t:.1f}" for t in v)  # noqa: E731
    record("reference", f"35-run sweep, the reference checkout {reference.name}", ref, None,
           f"median of {rounds} ({shown(times['reference'])} s)")
    record("reference", "35-run sweep, this code, alternated with it", this, this / ref,
           f"median of {rounds} ({shown(times['this'])} s); ratio = this / the reference")


# Fixed slices of the studies, timed alternately against a reference checkout: the command, its
# arguments, and what the slice is.
STUDY_SLICES = {
    "paper": (["--only", *PAPER_CONTENT], f"--only {' '.join(PAPER_CONTENT)} (Adam only)"),
    "designs": (["seed=0"], "seed=0: one seed of its 5"),
    "inputs": (["system=vanderpol", "seed=0"], "system=vanderpol seed=0: one system and seed of its 5 x 5"),
}


def _study_seconds(study: str, args: list[str], code: Path) -> float:
    """One study slice from empty folders, with the suite of ``code`` first on the path (its
    subprocesses too): the command's wall seconds (NaN if it failed)."""
    import os

    with tempfile.TemporaryDirectory() as tmp:
        env = {**os.environ, "PYTHONPATH": str(code)}
        t0 = time.perf_counter()
        out = subprocess.run([sys.executable, "-m", f"bench.{study}", "--results-dir", f"{tmp}/res",
                              "--work-dir", f"{tmp}/work", *args], cwd=tmp, env=env, capture_output=True, text=True)
        seconds = time.perf_counter() - t0
    if out.returncode not in (0, 1):
        print(f"{study} ({code}): exit {out.returncode}: {out.stderr.strip().splitlines()[-1:]}", file=sys.stderr)
        return math.nan
    return seconds


def bench_reference_studies(reference: Path, rounds: int = 2, only: tuple[str, ...] = tuple(STUDY_SLICES)) -> None:
    """Each study's slice (:data:`STUDY_SLICES`) by this code and by the checkout ``reference``,
    alternated ``rounds`` times from empty folders: the median wall times and the ratio."""
    import statistics

    for study in only:
        args, what = STUDY_SLICES[study]
        times: dict[str, list[float]] = {"this": [], "reference": []}
        for _ in range(rounds):
            for name, code in (("reference", reference), ("this", ROOT)):
                times[name].append(_study_seconds(study, args, code))
        this, ref = statistics.median(times["this"]), statistics.median(times["reference"])
        record("reference", f"bench.{study} {what}, the reference {reference.name}", ref, None,
               f"median of {rounds}")
        record("reference", f"bench.{study} {what}, this code", this, this / ref,
               f"median of {rounds}, alternated; ratio = this / the reference")


def bench_stacking(rounds: int = 3, K: int = 8) -> None:
    """The inputs study's own training stacked or not (see the module docstring, item 13), one
    thread, alternated ``rounds`` times; medians per member."""
    import statistics

    from bench.data.input_gain import GainProblem, GainSettings, learn_input_gains

    torch.set_num_threads(1)
    n, n_z, m, N = 2, 5, 1, 1000  # the inputs study's Van der Pol: kkl.affine_samples = 1000, 300 steps

    def problem(seed: int) -> GainProblem:
        rng = np.random.default_rng(seed)
        arrays = [rng.standard_normal(shape) for shape in ((N, n), (N, n_z), (N, n), (N, n), (N, 1), (N, m))]
        return GainProblem(*arrays, -np.diag(np.arange(1.0, n_z + 1)), np.ones(n_z), seed)

    settings = GainSettings(steps=300, samples=N)
    problems = [problem(s) for s in range(K)]
    learn_input_gains(problems[:1], GainSettings(steps=5, samples=N))  # warm up
    alone, stacked = [], []
    for _ in range(rounds):
        t0 = time.perf_counter()
        for p in problems:
            learn_input_gains([p], settings)
        alone.append((time.perf_counter() - t0) / K)
        t0 = time.perf_counter()
        learn_input_gains(problems, settings)
        stacked.append((time.perf_counter() - t0) / K)
    a, b = statistics.median(alone), statistics.median(stacked)
    record("stacking", "an input gain Psi alone (per gain)", a, None, f"{N} samples, 300 full-batch Adam steps, float64")
    record("stacking", f"an input gain Psi in a stack of {K} (per gain)", b, b / a, f"ratio = stacked / alone; median of {rounds}")

    B, P, H = 128, 20, 16  # a minibatch, kkl.hyper_points, kkl.hyper_hidden
    lstms = [torch.nn.LSTM(m, H, batch_first=True) for _ in range(K)]
    xs = [torch.randn(B, P, m) for _ in range(K)]
    block = torch.nn.LSTM(K * m, K * H, batch_first=True)
    xb = torch.randn(B, P, K * m)
    W_ih = torch.randn(K, 4 * H, m, requires_grad=True)
    W_hh = torch.randn(K, 4 * H, H, requires_grad=True)
    b_ih = torch.randn(K, 1, 4 * H, requires_grad=True)
    b_hh = torch.randn(K, 1, 4 * H, requires_grad=True)
    xk = torch.randn(K, B, P, m)

    def separate() -> None:
        for lstm, x in zip(lstms, xs):
            lstm(x)[1][0].sum().backward()

    def block_diagonal() -> None:
        block(xb)[1][0].sum().backward()

    def written_out() -> None:
        h, c = torch.zeros(K, B, H), torch.zeros(K, B, H)
        gates_in = torch.baddbmm(b_ih, xk.reshape(K, B * P, m), W_ih.transpose(1, 2)).reshape(K, B, P, 4 * H)
        for step in range(P):
            i, f, g, o = (gates_in[:, :, step] + torch.baddbmm(b_hh, h, W_hh.transpose(1, 2))).chunk(4, -1)
            c = torch.sigmoid(f) * c + torch.sigmoid(i) * torch.tanh(g)
            h = torch.sigmoid(o) * torch.tanh(c)
        h.sum().backward()

    times: dict[str, list[float]] = {"separate": [], "block": [], "written": []}
    for _ in range(rounds):
        for name, fn in (("separate", separate), ("block", block_diagonal), ("written", written_out)):
            fn()
            t0 = time.perf_counter()
            for _ in range(20):
                fn()
            times[name].append((time.perf_counter() - t0) / 20)
    base = statistics.median(times["separate"])
    record("stacking", f"HyperKKL's LSTM encoder, {K} decoders: {K} torch.nn.LSTM calls", base, None,
           f"forward and backward, minibatch {B}, window {P}, hidden {H}")
    record("stacking", f"the same as one block-diagonal torch.nn.LSTM (hidden {K * H})",
           statistics.median(times["block"]), statistics.median(times["block"]) / base,
           "ratio = this / the separate calls; the off-diagonal blocks are arithmetic the stack pays for")
    record("stacking", "the same as a written-out LSTM stacked over the decoders",
           statistics.median(times["written"]), statistics.median(times["written"]) / base,
           f"ratio = this / the separate calls; {P} steps of small kernels instead of the fused one")


def _write_csv(path: Path, rows: list[dict]) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    with open(path, "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=["benchmark", "variant", "seconds", "ratio", "note"])
        w.writeheader()
        w.writerows(rows)


def _update_csv(path: Path, rows: list[dict]) -> None:
    """Replace the rows of ``path`` whose benchmark this run measured by this run's rows."""
    names = {r["benchmark"] for r in rows}
    kept = []
    if path.exists():
        with open(path, newline="") as fh:
            kept = [r for r in csv.DictReader(fh) if r["benchmark"] not in names]
    _write_csv(path, [*kept, *rows])
    print(f"updated {path}")


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python benchmarks/perf.py", description=__doc__.splitlines()[0])
    parser.add_argument("--epochs", type=int, default=20, help="epochs per network in the training benchmark")
    parser.add_argument("--out", default=str(ROOT / "results" / "perf.csv"))
    parser.add_argument("--skip-run", action="store_true", help="leave out the bench.run timing")
    parser.add_argument("--reference", type=Path, default=None,
                        help="a checkout of another version (git worktree add DIR COMMIT): its 35-run "
                             "sweep timed alternately with this code's")
    parser.add_argument("--only", choices=["sweep", "table", "paper", "steps", "profile", "compile", "batching", "identity",
                                           "hydra", "stacking", "reference"],
                        help="run one benchmark only (no CSV; reference: the sweep and the study slices "
                             "against --reference)")
    parser.add_argument("--route", choices=ROUTES, help=argparse.SUPPRESS)  # (one route's step, for --only compile)
    parser.add_argument("--route-size", type=int, nargs=3, default=[35, 64, 300], help=argparse.SUPPRESS)  # K B steps
    parser.add_argument("--update", action="store_true",
                        help="with --only: replace that benchmark's rows of the CSV by this run's (the other rows kept)")
    args = parser.parse_args(argv)
    if args.route:
        K, B, steps = args.route_size
        print(route_step_seconds(args.route, steps, K, B))
        return 0
    if args.only == "reference":
        if args.reference is None:
            parser.error("--only reference needs --reference DIR")
        bench_reference(args.reference)
        bench_reference_step(args.reference)
        bench_reference_studies(args.reference)
        return 0
    if args.only:
        known = {"sweep": bench_sweep, "table": bench_table, "paper": bench_paper, "steps": bench_steps,
         "profile": bench_profile, "compile": lambda: (bench_compile(), bench_compile_routes()), "batching": bench_batching, "identity": bench_identity, "hydra": bench_hydra,
         "stacking": bench_stacking}
        known[args.only]()
        if args.update:
            _update_csv(Path(args.out), ROWS)
        return 0
    bench_sweep()
    if args.reference is not None:
        bench_reference(args.reference)
        bench_reference_step(args.reference)
        bench_reference_studies(args.reference)
    bench_paper()
    bench_table()
    bench_training(args.epochs)
    bench_compile()
    bench_compile_routes()
    bench_lipsdp()
    bench_data()
    bench_batching()
    bench_identity()
    bench_hydra()
    bench_stacking()
    if not args.skip_run:
        bench_run()
    record("memory", "peak RSS of this process", 0.0, None,
           f"{resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024:.0f} MiB")
    _write_csv(Path(args.out), ROWS)
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
