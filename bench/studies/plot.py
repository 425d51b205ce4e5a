"""``python -m bench.plot DIR --paper``: the paper's figures (and three more) from the CSVs in DIR alone
(default ``results/paper``): ``runs.csv``, ``sample.csv``, ``trajectories.csv``.

Every point is the mean over seeds with the spread (min to max) shaded; reference methods are
dashed horizontal lines."""

from __future__ import annotations

from pathlib import Path
from typing import NamedTuple

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import pandas as pd  # noqa: E402

from bench.store.results import load  # noqa: E402
from bench.sweep.pool import Workers  # noqa: E402

FIGURES = ["fig_1_sample", "fig_2_training", "fig_3_noisy_environments", "fig_4_trajectories",
           "fig_5_bound", "fig_6_filter_dimension", "fig_7_exact_lipschitz"]
class Protocol(NamedTuple):
    """A training protocol of the wm sweeps, as the figures and the report name it."""

    key: str
    header: str  # the report's column
    label: str  # the figures' titles
    fig2: str  # its Fig. 2 experiment
    fig3: str | None  # its Fig. 3 experiment (None: not run)
    suffix: str  # of its figure files ("": the main figures)


# The paper's own (SGD, batch 64) draws the main figures; the report's columns in this order.
PROTOCOLS = (Protocol("sgd64", "SGD, batch 64 (paper)", "SGD at lr 1e-3, batch 64 (the paper's protocol)",
                      "fig2_sgd", "fig3_sgd", ""),
             Protocol("sgd1", "SGD, batch 1 (paper)", "SGD at lr 1e-3, batch 1 (the paper's protocol)",
                      "fig2_sgd1", None, "_sgd1"),
             Protocol("adam", "Adam (suite default)", "Adam, cosine schedule (the suite's default)",
                      "fig2", "fig3", "_adam"))


def band(ax, df: pd.DataFrame, x: str, y: str, **kw) -> None:  # noqa: ANN001
    g = df.groupby(x)[y]
    mean, lo, hi = g.mean(), g.min(), g.max()
    line, = ax.plot(mean.index, mean.values, marker=kw.pop("marker", "o"), **kw)
    ax.fill_between(mean.index, lo.values, hi.values, color=line.get_color(), alpha=0.18, lw=0)


def example_runs(rows: pd.DataFrame, gamma: float | None) -> list[tuple[str, Path]]:
    """Seed 0's runs trained on the recordings that a recorded study draws: wm at ``gamma``
    (its best by validation), the mlp and the EKF, as (label, run directory)."""
    picks = []
    for label, sel in ((f"wm (gamma={gamma:g})", (rows.method == "wm") & (rows.gamma == gamma)),
                       ("mlp", rows.method == "mlp"), ("ekf", rows.method == "ekf")):
        d = rows[sel & (rows.seed == 0) & (rows["data.train_on"] == "recordings")]
        if len(d):
            picks.append((label, Path(d.run_dir.iloc[0])))
    return picks


# No creation date or version stamp in the files: regenerated from the same tables, every figure
# is the same bytes (a shipped figure shows as changed only when its numbers do).
PNG_METADATA = {"Software": None}
PDF_METADATA = {"Creator": None, "Producer": None, "CreationDate": None}


def save_figure(fig, out_dir: Path, name: str) -> list[Path]:  # noqa: ANN001
    paths = [out_dir / f"{name}.png", out_dir / f"{name}.pdf"]
    fig.savefig(paths[0], dpi=130, bbox_inches="tight", metadata=PNG_METADATA)
    fig.savefig(paths[1], bbox_inches="tight", metadata=PDF_METADATA)
    plt.close(fig)
    return paths


def fig_sample(out_dir: Path) -> list[Path]:
    s = pd.read_csv(out_dir / "sample.csv")
    fig = plt.figure(figsize=(10, 4.2))
    ax = fig.add_subplot(1, 2, 1, projection="3d")
    ax.scatter(s.x1, s.x2, s.x3, s=2, c="k")
    ax.set(xlabel="x1", ylabel="x2", zlabel="x3", title="(a) x sample")
    ax = fig.add_subplot(1, 2, 2, projection="3d")
    sc = ax.scatter(s.z2, s.z3, s.z4, s=2, c=s.z1, cmap="viridis")
    ax.set(xlabel="z2", ylabel="z3", zlabel="z4", title="(b) z sample (colour: z1)")
    fig.colorbar(sc, ax=ax, shrink=0.6, label="z1")
    return save_figure(fig, out_dir, FIGURES[0])


def fig_training(df: pd.DataFrame, out_dir: Path, exp: str = "fig2_sgd", label: str = PROTOCOLS[0].label,
                 suffix: str = "") -> list[Path]:
    wm = df[(df.experiment == exp) & (df.status == "ok")]
    ref = df[(df.experiment == "fig2_ref") & (df.status == "ok")]
    sigmas = sorted(wm.noise.unique())
    fig, axes = plt.subplots(1, len(sigmas), figsize=(4.6 * len(sigmas), 3.8), squeeze=False)
    for ax, sigma in zip(axes[0], sigmas):
        d = wm[wm.noise == sigma]
        band(ax, d, "gamma", "train_mse", color="C0", marker="v", label="training loss")
        band(ax, d, "gamma", "val_mse", color="C0", marker="o", ls="--", label="validation loss")
        for method, color in (("mlp", "C3"), ("pon", "C4")):
            r = ref[(ref.noise == sigma) & (ref.method == method)]
            if len(r):
                ax.axhline(r.val_mse.mean(), color=color, ls=":", label=f"{method} validation (Adam)")
        ax.set(xscale="log", yscale="log", xlabel="prior bound γ", ylabel="loss (mean ‖x̂ − x‖²)",
               title=f"σ = {sigma:g}")
        ax2 = ax.twinx()
        gam = sorted(d.gamma.unique())
        ax2.plot(gam, gam, "o-", color="C2", label="prior bound γ")
        band(ax2, d, "gamma", "lip_sdp", color="C2", marker="v", ls="--", label="posterior (LipSDP)")
        ax2.set(yscale="log", ylabel="Lipschitz constant")
        if sigma == sigmas[0]:
            h1, l1 = ax.get_legend_handles_labels()
            h2, l2 = ax2.get_legend_handles_labels()
            ax.legend(h1 + h2, l1 + l2, fontsize=7, loc="upper center")
    fig.suptitle(f"Fig. 2: losses and Lipschitz constants versus the prior bound ({wm.seed.nunique()} seeds; "
                 f"wm trained by {label})", fontsize=10)
    fig.tight_layout()
    return save_figure(fig, out_dir, FIGURES[1] + suffix)


def usable(df: pd.DataFrame) -> pd.DataFrame:
    """The rows that enter a mean: ok, and not flagged diverged (the one rule for every observer:
    reported apart, and averaged in only where a REPORT says so)."""
    diverged = df["diverged"].fillna(False).astype(bool) if "diverged" in df else False
    return df[(df.status == "ok") & ~diverged]


def best_by_validation(d: pd.DataFrame) -> float:
    """The gamma of lowest mean validation loss (never chosen on the test loss)."""
    return float(d.groupby("gamma").val_mse.mean().idxmin())


def fig_noisy(df: pd.DataFrame, out_dir: Path, exp: str = "fig3_sgd", label: str = PROTOCOLS[0].label,
              suffix: str = "") -> list[Path]:
    wm = usable(df[df.experiment == exp])
    ref = usable(df[df.experiment == "fig3_ref"])
    fig, axes = plt.subplots(1, 2, figsize=(11, 4.2), gridspec_kw={"width_ratios": [3, 1.4]})
    ax = axes[0]
    for i, sigma in enumerate(sorted(wm.test_noise.unique())):
        band(ax, wm[wm.test_noise == sigma], "gamma", "test_mse", color=f"C{i}", label=f"σ = {sigma:g}")
        for method, ls in (("ekf", ":"), ("ukf", "--")):
            e = ref[(ref.test_noise == sigma) & (ref.method == method)]
            if len(e):
                ax.axhline(e.test_mse.mean(), color=f"C{i}", ls=ls, lw=1)
    ax.set(xscale="log", yscale="log", xlabel="prior bound γ", ylabel="test loss (mean ‖x̂ − x‖²)",
           title="wm trained noiselessly; dotted: EKF, dashed: UKF in the same environment")
    ax.legend(fontsize=8)
    ax = axes[1]
    for method, marker in (("mlp", "s"), ("pon", "D"), ("ekf", "^"), ("ukf", "v")):
        r = ref[ref.method == method]
        if len(r):
            band(ax, r, "test_noise", "test_mse", marker=marker,
                  label=f"{method} (Adam)" if method in ("mlp", "pon") else method)
    if len(wm):
        g = best_by_validation(wm)
        best = wm[wm.gamma == g].groupby("test_noise").test_mse.mean()
        ax.plot(best.index, best.values, "k*-", label=f"wm, γ = {g:g} (by validation)")
    ax.set(xscale="log", yscale="log", xlabel="environment σ", title="references")
    ax.legend(fontsize=8)
    fig.suptitle(f"Fig. 3: errors of noiselessly trained observers in noisy environments ({wm.seed.nunique()} "
                 f"seeds; wm trained by {label})", fontsize=10)
    fig.tight_layout()
    return save_figure(fig, out_dir, FIGURES[2] + suffix)


def fig_trajectories(out_dir: Path) -> list[Path]:
    tr = pd.read_csv(out_dir / "trajectories.csv")
    sigmas = sorted(tr.test_noise.unique())
    n = sum(1 for c in tr.columns if c.startswith("x") and not c.endswith("_hat"))
    fig, axes = plt.subplots(n, len(sigmas), figsize=(3.3 * len(sigmas), 1.9 * n), sharex=True,
                             squeeze=False)
    for j, sigma in enumerate(sigmas):
        d = tr[tr.test_noise == sigma]
        for i in range(n):
            ax = axes[i, j]
            ax.plot(d.t, d[f"x{i + 1}"], "k", lw=1, label="true")
            ax.plot(d.t, d[f"x{i + 1}_hat"], "C1", lw=0.8, label="estimate")
            if j == 0:
                ax.set_ylabel(f"x{i + 1}")
            if i == 0:
                ax.set_title(f"σ = {sigma:g}")
        axes[-1, j].set_xlabel("t")
    axes[0, 0].legend(fontsize=7)
    fig.suptitle("Fig. 4: the γ = 10 noiselessly trained observer in noisy environments (seed 0)")
    fig.tight_layout()
    return save_figure(fig, out_dir, FIGURES[3])


def fig_bound(df: pd.DataFrame, out_dir: Path, exp: str = "fig2_sgd") -> list[Path]:
    wm = df[(df.experiment == exp) & (df.status == "ok")]
    sigmas = sorted(wm.noise.unique())
    fig, axes = plt.subplots(1, len(sigmas), figsize=(4.4 * len(sigmas), 3.6), squeeze=False)
    for ax, sigma in zip(axes[0], sigmas):
        d = wm[wm.noise == sigma]
        band(ax, d, "gamma", "bound", color="C3", label="Theorem 1 bound")
        band(ax, d, "gamma", "gen_mse", color="C0", label="measured R_S (noiseless test)")
        band(ax, d, "gamma", "train_mse", color="C0", ls="--", marker="v", label="R̂_S (training)")
        ax.set(xscale="log", yscale="log", xlabel="prior bound γ", title=f"σ = {sigma:g}")
    axes[0, 0].set_ylabel("loss")
    axes[0, 0].legend(fontsize=7)
    fig.suptitle("Fig. 5 (new): the generalization bound against the measured generalized loss "
                 f"(wm trained by {next((p.label for p in PROTOCOLS if p.fig2 == exp), exp)})", fontsize=10)
    fig.tight_layout()
    return save_figure(fig, out_dir, FIGURES[4])


def fig_filter_dimension(df: pd.DataFrame, out_dir: Path) -> list[Path]:
    """(Not in the paper) n_z = 4 (the paper's) against n_z = 7 = 2n + 1: validation loss, lip_T
    and Theorem 1's bound (as printed and as corrected) versus gamma, one column per sigma."""
    d = usable(df[df.experiment.isin(["fig2", "fig2_nz7"])])
    sigmas = sorted(d.noise.unique())
    fig, axes = plt.subplots(3, len(sigmas), figsize=(4.2 * len(sigmas), 9), squeeze=False)
    for j, sigma in enumerate(sigmas):
        for exp, label, color in (("fig2", "n_z = 4", "C0"), ("fig2_nz7", "n_z = 7", "C1")):
            e = d[(d.experiment == exp) & (d.noise == sigma)]
            band(axes[0, j], e, "gamma", "val_mse", color=color, label=label)
            band(axes[1, j], e, "gamma", "lip_T", color=color, label=label)
            band(axes[2, j], e, "gamma", "bound", color=color, label=f"{label}, as printed")
            band(axes[2, j], e, "gamma", "bound_corrected", color=color, ls="--", marker="v",
                  label=f"{label}, corrected")
        axes[0, j].set_title(f"σ = {sigma:g}")
        for i, ylabel in enumerate(("validation loss", "lip_T (estimate)", "Theorem 1 bound")):
            axes[i, j].set(xscale="log", yscale="log", xlabel="prior bound γ", ylabel=ylabel if j == 0 else None)
    axes[0, 0].legend(fontsize=8)
    axes[2, 0].legend(fontsize=7)
    fig.suptitle("Fig. 6 (new): the filter dimension, n_z = 4 against the existence condition's 2n + 1 = 7 "
                 "(both trained by Adam)", fontsize=10)
    fig.tight_layout()
    return save_figure(fig, out_dir, FIGURES[5])


def fig_exact(df: pd.DataFrame, out_dir: Path) -> list[Path]:
    """(Not in the paper) How tight the certificates are: lip_sdp / lip_exact and lip_lower /
    lip_exact versus gamma for the Fig. 2 networks, one panel per training protocol."""
    d = df[df.experiment.isin([p.fig2 for p in PROTOCOLS]) & (df.status == "ok")]
    d = d[d.lip_exact.notna()] if "lip_exact" in d else d.iloc[:0]
    shown = [p for p in PROTOCOLS if (d.experiment == p.fig2).any()]
    fig, axes = plt.subplots(1, len(shown), figsize=(4.4 * len(shown), 3.6), squeeze=False, sharey=True)
    for ax, p in zip(axes[0], shown):
        e = d[d.experiment == p.fig2].assign(sdp=lambda t: t.lip_sdp / t.lip_exact,
                                          lower=lambda t: t.lip_lower / t.lip_exact)
        for i, sigma in enumerate(sorted(e.noise.unique())):
            band(ax, e[e.noise == sigma], "gamma", "sdp", color=f"C{i}", label=f"LipSDP, σ = {sigma:g}")
            band(ax, e[e.noise == sigma], "gamma", "lower", color=f"C{i}", ls="--", marker="v",
                  label=f"lower bound, σ = {sigma:g}")
        ax.axhline(1.0, color="k", lw=0.8)
        ax.set(xscale="log", xlabel="prior bound γ", title=p.label.split(" (")[0], ylabel="bound / lip_exact")
    axes[0, 0].legend(fontsize=7)
    fig.suptitle("Fig. 7 (new): LipSDP and the sampled lower bound against the exact Lipschitz constant "
                 "(Fig. 2 networks)", fontsize=10)
    fig.tight_layout()
    return save_figure(fig, out_dir, FIGURES[6])


def figure_tasks(out_dir: str | Path) -> list[tuple]:
    """The figures whose table is present in ``out_dir``, as ``(function, *arguments)`` tasks
    (each returns the paths it wrote)."""
    out_dir = Path(out_dir)
    df = load(out_dir / "runs.csv")
    tasks: list[tuple] = []
    if (out_dir / "sample.csv").exists():
        tasks.append((fig_sample, out_dir))
    for p in PROTOCOLS:
        if (df.experiment == p.fig2).any():
            tasks.append((fig_training, df, out_dir, p.fig2, p.label, p.suffix))
        if p.fig3 is not None and (df.experiment == p.fig3).any():
            tasks.append((fig_noisy, df, out_dir, p.fig3, p.label, p.suffix))
    main2 = next((p.fig2 for p in PROTOCOLS if (df.experiment == p.fig2).any()), None)
    if main2 is not None:
        tasks.append((fig_bound, df, out_dir, main2))
    fig2_rows = df[df.experiment.isin([p.fig2 for p in PROTOCOLS])]
    if "lip_exact" in df and fig2_rows.lip_exact.notna().any():  # Fig. 7 shows the Fig. 2 networks
        tasks.append((fig_exact, df, out_dir))
    if (df.experiment == "fig2_nz7").any() and (df.experiment == "fig2").any():
        tasks.append((fig_filter_dimension, df, out_dir))
    if (out_dir / "trajectories.csv").exists():
        tasks.append((fig_trajectories, out_dir))
    return tasks


def plot_all(out_dir: str | Path, n_jobs: int = 2) -> list[Path]:
    """Every figure whose table is present in ``out_dir`` (:func:`figure_tasks`), drawn by
    ``n_jobs`` forked processes (:mod:`bench.sweep.pool`). Each figure is drawn by the same code in any
    process: the same bytes."""
    tasks = figure_tasks(out_dir)
    with Workers(min(n_jobs, len(tasks)) if len(tasks) > 1 else 1, preload=["matplotlib.pyplot", "pandas", __name__]) as workers:
        futures = [workers.submit(t[0], *t[1:]) for t in tasks]
        return [p for f in futures for p in f.result()]
