"""``python -m bench.tune_kalman``: choose the Kalman filters' process noise q per system and per
test-noise sigma on held-out seeds, and write the table the runs read (``conf/tuning/kalman.yaml``).

The declared search: for each system (default: every simulated one), ekf and ukf run over
q in GRID at each test sigma in SIGMAS, trained (their initial guess and P0) without noise, on
seeds 100 and 101 (the studies test on seeds 0-4: the tuning never sees their trajectories),
with the data of ``conf/experiment/paper_data.yaml``. Per (system, method, sigma) the q with the
lowest mean test loss over those seeds wins, among the q whose runs all finished without
diverging. A run with ``method.q=null`` (the default) reads the q of the nearest tabulated sigma
(see ``methods.kalman_base.tuned_q``).
"""

from __future__ import annotations

import sys
from pathlib import Path

import pandas as pd
import yaml

from methods.kalman_base import tuning_table

GRID = [0.0, 1e-8, 1e-7, 1e-6, 1e-5, 1e-4, 1e-3, 1e-2, 1e-1]
SIGMAS = [0.1, 0.3, 1.0, 3.0, 10.0]
SEEDS = [100, 101]
METHODS = ["ekf", "ukf"]


def sweep(system: str, work_dir: Path, extra: list[str]) -> int:
    """The search's runs of one system, through the batched launcher (its command line, a
    process of its own); the exit code."""
    import subprocess

    from bench.sweep.pool import study_env

    argv = ["-m", "hydra/launcher=batched", "+experiment=paper_data", f"system={system}",
            f"method={','.join(METHODS)}", "method.q=" + ",".join(f"{q:g}" for q in GRID),
            "test_noise=" + ",".join(f"{s:g}" for s in SIGMAS), "noise=0",
            "seed=" + ",".join(str(s) for s in SEEDS), f"results_dir={work_dir}",
            f"hydra.sweep.dir={work_dir}/multirun/{system}", *extra]
    print(f"[tune] {system}: python -m bench.run {' '.join(argv)}", file=sys.stderr, flush=True)
    return subprocess.run([sys.executable, "-m", "bench.run", *argv], env=study_env()).returncode


def choose(df: pd.DataFrame) -> tuple[dict, dict]:
    """``{system: {method: {sigma: q}}}`` and the winners' mean test loss, from the search's rows."""
    table: dict = {}
    losses: dict = {}
    df = df[df.method.isin(METHODS) & df.seed.isin(SEEDS)]
    # one row per setting: the latest (a rerun of changed code writes new run ids beside the old)
    df = df.drop_duplicates(["system", "method", "test_noise", "seed", "method.q"], keep="last")
    for (system, method, sigma), d in df.groupby(["system", "method", "test_noise"]):
        good = d.groupby("method.q").filter(
            lambda g: len(g) == len(SEEDS) and (g.status == "ok").all() and not g.diverged.astype(bool).any())
        if good.empty:
            continue  # every q diverged or failed: no entry, the run falls back (and says diverged)
        mean = good.groupby("method.q").test_mse.mean()
        table.setdefault(system, {}).setdefault(method, {})[float(sigma)] = float(mean.idxmin())
        losses.setdefault(system, {}).setdefault(method, {})[float(sigma)] = float(f"{mean.min():.4g}")
    return table, losses


def write_table(path: Path, table: dict, losses: dict, systems: list[str]) -> None:
    header = (
        "# Written by `python -m bench.tune_kalman` (rerun it rather than edit): the Kalman filters'\n"
        "# process noise q per system, method and test-noise sigma, chosen on held-out seeds.\n"
        "# A run with method.q=null reads the q of the nearest tabulated sigma (sigma = 0: the smallest).\n")
    body = {"search": {"grid": GRID, "test_noise": SIGMAS, "seeds": SEEDS, "noise": 0.0,
                       "data": "conf/experiment/paper_data.yaml", "systems": systems,
                       "criterion": "lowest mean test_mse over the seeds, no run diverged"},
            "q": table, "test_mse": losses}
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(header + yaml.safe_dump(body, sort_keys=True, default_flow_style=None))
    tuning_table.cache_clear()
