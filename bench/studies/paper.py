"""``python -m bench.paper``: reproduce the paper's case study from scratch.

Runs the sweeps of ``conf/experiment/fig*.yaml`` through the batched launcher (networks trained
as stacks, both cores), one after another in one process, then collects the tables under ``results/paper/`` (``runs.csv`` in the
runs.csv schema, the ``experiment`` column telling the figures apart; ``sample.csv`` and
``trajectories.csv`` for Figs. 1 and 4), draws the figures (``bench.studies.plot``) and writes
``REPORT.md`` (``bench.studies.report``).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd

from bench.store.results import load
from bench.studies.study import (
    merge_into,
    swept_rows,
    write_table,
)

# What the figures' workers need (not torch: their server starts in a second)
FIGURE_PRELOAD = ["matplotlib.pyplot", "pandas", "bench.studies.plot"]

# The sweeps' networks are trained together before any sweep's jobs run (fig1 and fig4 evaluate
# fig3's gamma = 10, seed 0 network), and the jobs of all of them run together.
# The default run: the figures' wm sweeps under the suite's Adam default and under the paper's
# SGD (batch 64), the references (the filters told the test noise, and told only the training
# noise), the filter-dimension study and the initialization variant at gamma = 1000.
EXPERIMENTS = ["fig3", "fig3_sgd", "fig1", "fig4", "fig2", "fig2_sgd", "fig2_ref", "fig3_ref", "fig3_ref_honest",
               "fig2_nz7", "fig2_sgd_init", "fig3_sgd_init"]
# Run once on request (--only fig2_sgd1: plain SGD, batch 1, about a quarter of an hour); its
# rows are collected with the others.
EXTRA_EXPERIMENTS = ["fig2_sgd1"]
ALL_EXPERIMENTS = EXPERIMENTS + EXTRA_EXPERIMENTS


def collect(work_dir: Path, out_dir: Path, experiments: list[str], overwrite: bool = False,
            overrides: list[str] | None = None) -> tuple[pd.DataFrame, bool]:
    """The paper's rows (one per run) and the sample / trajectory tables for Figs. 1 and 4; and
    whether ``runs.csv`` was written (False: the same rows as before). The rows of
    ``experiments`` come from ``work_dir``, those of the others stay as ``out_dir`` holds them
    (:func:`bench.studies.study.merge_into`: :class:`NotWritten` if rows would be lost), those
    the last sweeps of ``experiments`` made with ``overrides`` (:func:`bench.studies.study.swept_rows`)."""
    df = swept_rows(load(work_dir), work_dir, experiments, overrides or [])
    df = merge_into(out_dir, df[df.experiment.isin(experiments)], experiments, overwrite)
    df = df.sort_values(["experiment", "method", "noise", "test_noise", "gamma", "seed"], kind="stable")
    out_dir.mkdir(parents=True, exist_ok=True)
    written = write_table(df, out_dir / "runs.csv")
    df = load(out_dir / "runs.csv")  # the table as shipped: the report and figures read only it
    fig1 = df[(df.experiment == "fig1") & (df.status == "ok")]
    if len(fig1) and (Path(fig1.run_dir.iloc[0]) / "sample.npz").is_file():
        s = np.load(Path(fig1.run_dir.iloc[0]) / "sample.npz", allow_pickle=False)
        cols = {f"x{i + 1}": s["x"][:, i] for i in range(s["x"].shape[1])}
        cols |= {f"z{i + 1}": s["z"][:, i] for i in range(s["z"].shape[1])}
        pd.DataFrame(cols).to_csv(out_dir / "sample.csv", index=False)
    frames = []
    for _, row in df[(df.experiment == "fig4") & (df.status == "ok")].iterrows():
        if not (Path(row.run_dir) / "estimates.npz").is_file():  # kept from the table: so is its csv
            frames = []
            break
        e = np.load(Path(row.run_dir) / "estimates.npz", allow_pickle=False)
        k0 = int(e["k_burn"])
        k1 = k0 + int(round(10.0 / (e["t"][1] - e["t"][0])))  # 10 time units, as the paper shows
        part = {"test_noise": row.test_noise, "t": e["t"][k0:k1]}
        for i in range(e["x"].shape[1]):
            part[f"x{i + 1}"] = e["x"][k0:k1, i]
            part[f"x{i + 1}_hat"] = e["x_hat"][k0:k1, i]
        frames.append(pd.DataFrame(part))
    if frames:
        pd.concat(frames).to_csv(out_dir / "trajectories.csv", index=False)
    return df, written
