"""``python -m bench.designs``: the Lipschitz designs side by side, from scratch (not in the paper).

Runs ``conf/experiment/designs.yaml`` (wm, sn, orth, aol over gamma in {1, ..., 1000} x training
noise sigma in {1, 5, 10} x 5 seeds, the Fig. 2 protocol) and ``designs_fig3.yaml`` (the same
designs trained without noise and tested at sigma in {0.1, ..., 10}, the Fig. 3 protocol) with
the batched launcher, and writes under ``results/designs/``: ``runs.csv`` (the runs.csv schema),
the figures below, ``timings.csv`` and ``REPORT.md``.

- ``fig_val_vs_gamma``: validation loss versus the prior bound gamma, one panel per sigma, a line
  per design (the Fig. 2 layout);
- ``fig_front``: validation loss versus the certified posterior constant lip_sdp, the
  accuracy-versus-certified-robustness front, one marker per design;
- ``fig_tightness``: lip_sdp / gamma versus gamma, how much of its budget each design uses;
- ``fig_noisy_environments``: test loss versus gamma on the Fig. 3 protocol, one panel per test
  sigma.

The verdicts' rule (REPORT.md states it too): two designs are compared on the same seeds (a seed
fixes the data, so the comparison is paired) by a two-sided paired t-test at the 5 % level over
the seeds, after Holm's correction over every cell of a table; a difference it does not find is
reported as "no difference within the seeds' spread".
"""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import pandas as pd  # noqa: E402

from bench.studies.plot import band, save_figure  # noqa: E402
from bench.studies.stats import LEVEL, Paired, family_verdicts, paired_test  # noqa: E402

EXPERIMENTS = ["designs", "designs_fig3"]
DESIGNS = ["wm", "sn", "orth", "aol"]
MARKERS = {"wm": "o", "sn": "s", "orth": "^", "aol": "D"}
TOLERANCE = 1e-6  # lip_sdp <= gamma (1 + TOLERANCE): the certificate's verification margin


def by_seed(d: pd.DataFrame, design: str, col: str, index: str = "gamma") -> pd.DataFrame:
    """``col`` of one design as a table: rows ``index``, columns seeds."""
    return d[d.method == design].pivot_table(index=index, columns="seed", values=col)


def budget_front(d: pd.DataFrame, design: str, budgets: list[float]) -> pd.DataFrame:
    """Per seed, the lowest validation loss the design reaches with a certified constant within
    each budget L: min over gamma of val_mse subject to lip_sdp <= L (1 + TOLERANCE); rows budgets,
    columns seeds (empty where no network of that seed meets the budget)."""
    rows = {}
    for L in budgets:
        ok = d[(d.method == design) & (d.lip_sdp <= L * (1 + TOLERANCE))]
        rows[L] = ok.groupby("seed").val_mse.min()
    return pd.DataFrame(rows).T


# --- figures -----------------------------------------------------------------------------------

def _panels(n: int, title: str):  # noqa: ANN202
    fig, axes = plt.subplots(1, n, figsize=(4.2 * n, 3.6), squeeze=False)
    fig.suptitle(title, y=1.03)
    return fig, axes[0]


def _per_gamma(d: pd.DataFrame, y: str, group: str, title: str, ylabel: str, label: str,
               out_dir: Path, name: str) -> list[Path]:
    """``y`` versus gamma, a line per design (mean, min-max over seeds), a panel per ``group``."""
    sigmas = sorted(d[group].unique())
    fig, axes = _panels(len(sigmas), title)
    for ax, sigma in zip(axes, sigmas):
        for i, m in enumerate(DESIGNS):
            band(ax, d[(d[group] == sigma) & (d.method == m)], "gamma", y, color=f"C{i}",
                  marker=MARKERS[m], label=m)
        ax.set(xscale="log", yscale="log", xlabel="prior bound γ", title=f"{label} = {sigma:g}")
    axes[0].set_ylabel(ylabel)
    axes[0].legend()
    return save_figure(fig, out_dir, name)


def fig_val_vs_gamma(d: pd.DataFrame, out_dir: Path) -> list[Path]:
    return _per_gamma(d, "val_mse", "noise", "validation loss versus the prior bound (mean, min-max over seeds)",
                      "validation loss", "σ", out_dir, "fig_val_vs_gamma")


def fig_front(d: pd.DataFrame, out_dir: Path) -> list[Path]:
    sigmas = sorted(d.noise.unique())
    fig, axes = _panels(len(sigmas), "accuracy versus certified robustness (one point per γ: mean over seeds)")
    for ax, sigma in zip(axes, sigmas):
        for i, m in enumerate(DESIGNS):
            g = d[(d.noise == sigma) & (d.method == m)].groupby("gamma")
            ax.plot(g.lip_sdp.mean(), g.val_mse.mean(), marker=MARKERS[m], color=f"C{i}", label=m)
        ax.set(xscale="log", yscale="log", xlabel="certified lip_sdp", title=f"σ = {sigma:g}")
    axes[0].set_ylabel("validation loss")
    axes[0].legend()
    return save_figure(fig, out_dir, "fig_front")


def fig_tightness(d: pd.DataFrame, out_dir: Path) -> list[Path]:
    return _per_gamma(d.assign(used=d.lip_sdp / d.gamma), "used", "noise",
                      "share of the prior bound used: lip_sdp / γ (mean, min-max over seeds)", "lip_sdp / γ",
                      "σ", out_dir, "fig_tightness")


def fig_noisy_environments(d: pd.DataFrame, out_dir: Path) -> list[Path]:
    return _per_gamma(d, "test_mse", "test_noise", "trained without noise, tested at σ (mean, min-max over seeds)",
                      "test loss", "test σ", out_dir, "fig_noisy_environments")


# --- the report --------------------------------------------------------------------------------

def _verdict_counts(verdicts: list[str], raw: list[str]) -> str:
    """Counts of a design's verdicts after Holm's correction (and uncorrected, where they differ)."""
    n = len(verdicts)
    lower, higher = verdicts.count("lower"), verdicts.count("higher")
    text = f"wm lower at {lower}/{n}, higher at {higher}/{n}, no difference at {n - lower - higher}/{n}"
    return text if verdicts == raw else text + f" (uncorrected: lower at {raw.count('lower')}, higher at {raw.count('higher')})"


def _table_cells(tests: dict[tuple[float, str], Paired]) -> tuple[dict[tuple[float, str], str], dict[str, tuple[list[str], list[str]]]]:
    """The cells of one table (a test per row and design), their verdicts after Holm's correction
    over the whole table, and each design's corrected and uncorrected verdicts in row order."""
    keys = list(tests)
    corrected, raw = family_verdicts([tests[k] for k in keys])
    cells, per_design = {}, {}
    for k, v, r in zip(keys, corrected, raw):
        t = tests[k]
        cells[k] = _cell(t.mean, t.se, v)
        per_design.setdefault(k[1], ([], []))
        per_design[k[1]][0].append(v)
        per_design[k[1]][1].append(r)
    return cells, per_design


def _cell(mean: float, se: float, verdict: str) -> str:
    sign = {"lower": " (wm lower)", "higher": " (wm higher)", "no difference": ""}[verdict]
    return f"{mean:+.3g} ± {se:.2g}{sign}"


def comparison_tables(d: pd.DataFrame, col: str, group: str) -> tuple[list[str], list[str]]:
    """Per ``group`` value (sigma), wm against each other design at equal gamma: the mean paired
    difference of ``col`` (wm minus the design) ± its standard error per gamma, and a summary line
    per design."""
    lines, summary = [], []
    for sigma in sorted(d[group].unique()):
        ds = d[d[group] == sigma]
        gammas = sorted(ds.gamma.unique())
        lines += [f"σ = {sigma:g}:", "", "| γ | " + " | ".join(f"wm − {m}" for m in DESIGNS[1:]) + " |",
                  "|---|" + "---|" * (len(DESIGNS) - 1)]
        wm = by_seed(ds, "wm", col)
        cells, per_design = _table_cells({(g, m): paired_test(wm.loc[g], by_seed(ds, m, col).loc[g])
                                          for g in gammas for m in DESIGNS[1:]})
        for g in gammas:
            lines.append(f"| {g:g} | " + " | ".join(cells[g, m] for m in DESIGNS[1:]) + " |")
        lines.append("")
        for m, (vs, raw) in per_design.items():
            summary.append(f"- σ = {sigma:g}, wm against {m}: {_verdict_counts(vs, raw)} of the γ values.")
    return lines, summary


def front_tables(d: pd.DataFrame) -> tuple[list[str], list[str]]:
    """wm against each design at equal certified budget L (the best validation loss with
    lip_sdp <= L), per sigma."""
    budgets = sorted(d.gamma.unique())
    lines, summary = [], []
    for sigma in sorted(d.noise.unique()):
        ds = d[d.noise == sigma]
        fronts = {m: budget_front(ds, m, budgets) for m in DESIGNS}
        lines += [f"σ = {sigma:g}:", "", "| budget L | " + " | ".join(f"{m}" for m in DESIGNS) + " | "
                  + " | ".join(f"wm − {m}" for m in DESIGNS[1:]) + " |", "|---|" + "---|" * (2 * len(DESIGNS) - 1)]
        cells, per_design = _table_cells({(L, m): paired_test(fronts["wm"].loc[L], fronts[m].loc[L])
                                          for L in budgets for m in DESIGNS[1:]})
        for L in budgets:
            means = [f"{fronts[m].loc[L].mean():.3g}" for m in DESIGNS]
            lines.append(f"| {L:g} | " + " | ".join(means) + " | " + " | ".join(cells[L, m] for m in DESIGNS[1:]) + " |")
        lines.append("")
        for m, (vs, raw) in per_design.items():
            summary.append(f"- σ = {sigma:g}, wm against {m} at equal certified budget: {_verdict_counts(vs, raw)} budgets.")
    return lines, summary


def best_designs(d: pd.DataFrame) -> list[str]:
    """Per sigma, each design's lowest mean validation loss over gamma, and the designs whose
    best is not distinguishable from the overall best (paired over seeds at their best gammas)."""
    lines = ["| σ | " + " | ".join(f"{m} (best γ)" for m in DESIGNS) + " | best | tied with the best |",
             "|---|" + "---|" * (len(DESIGNS) + 2)]
    for sigma in sorted(d.noise.unique()):
        ds = d[d.noise == sigma]
        best = {}
        for m in DESIGNS:
            means = ds[ds.method == m].groupby("gamma").val_mse.mean()
            best[m] = (float(means.idxmin()), float(means.min()))
        top = min(DESIGNS, key=lambda m: best[m][1])
        top_seeds = by_seed(ds, top, "val_mse").loc[best[top][0]]
        others = [m for m in DESIGNS if m != top]
        verdicts = family_verdicts([paired_test(by_seed(ds, m, "val_mse").loc[best[m][0]], top_seeds)
                                    for m in others])[0]  # Holm over the designs set against the best
        tied = [m for m, v in zip(others, verdicts) if v == "no difference"]
        cells = [f"{best[m][1]:.4g} ({best[m][0]:g})" for m in DESIGNS]
        lines.append(f"| {sigma:g} | " + " | ".join(cells) + f" | {top} | {', '.join(tied) or 'none'} |")
    return lines


def agreement_rows(fig2: pd.DataFrame) -> list[str]:
    """Per sigma, each design's rank correlation across gamma of mean val_mse and test_mse."""
    from bench.studies.stats import val_test_agreement

    rows = []
    for sigma, d in fig2.groupby("noise"):
        cells = []
        for m in DESIGNS:
            rho, _, n = val_test_agreement(d[d.method == m])
            cells.append(f"{rho:.2f}" if n >= 3 else "-")
        rows.append(f"| {sigma:g} | " + " | ".join(cells) + " |")
    return rows


def write_report(out_dir: Path, df: pd.DataFrame, timings: dict[str, float]) -> Path:
    ok = df[df.status == "ok"]
    fig2, fig3 = ok[ok.experiment == "designs"], ok[ok.experiment == "designs_fig3"]
    n_seeds = fig2.seed.nunique()
    bounded = ok[ok.method.isin(DESIGNS)]
    over = bounded[bounded.lip_sdp > bounded.gamma * (1 + TOLERANCE)]
    below = bounded[bounded.lip_lower > bounded.lip_sdp]
    lines = [
        "# The Lipschitz designs side by side", "",
        "Written by `python -m bench.designs` from `runs.csv` alone (not in the paper). wm, sn, orth and aol "
        "(the methods table of the README) are ReLU networks of the same widths "
        f"({', '.join(sorted(ok.hidden.astype(str).unique()))}), trained exactly alike "
        f"({', '.join(sorted(ok.optimizer.unique()))}, {', '.join(str(e) for e in sorted(ok.epochs.unique()))} "
        f"epochs, the same data per seed), each with a prior bound γ that holds by construction.",
        "",
        f"Rows: {len(df)} ({len(ok)} ok). Fig. 2 protocol (`designs`): {len(fig2)} rows, γ ∈ "
        f"{{{', '.join(f'{g:g}' for g in sorted(fig2.gamma.unique()))}}} × training noise σ ∈ "
        f"{{{', '.join(f'{s:g}' for s in sorted(fig2.noise.unique()))}}} × {n_seeds} seeds, tested at the "
        f"training σ. Fig. 3 protocol (`designs_fig3`): {len(fig3)} rows, trained without noise, tested at σ ∈ "
        f"{{{', '.join(f'{s:g}' for s in sorted(fig3.test_noise.unique()))}}}.",
        "",
        "**The rule.** Two designs are compared on the same seeds (a seed fixes the data, so the "
        f"comparison is paired) by a two-sided paired t-test at the {LEVEL:.0%} level over the seeds, after Holm's "
        "correction over every cell of its table (the uncorrected counts beside the summaries where they differ). "
        "A cell gives the mean difference wm − design ± its standard error; it says \"wm lower\" or \"wm higher\" "
        "only where the corrected test finds a difference, and otherwise there is no difference within the seeds' "
        "spread.",
        "",
        "## Certificates", "",
        f"Every row: lip_lower ≤ lip_sdp ≤ γ·(1 + {TOLERANCE:g}): {len(over)} rows above γ·(1 + {TOLERANCE:g}), "
        f"{len(below)} rows with lip_lower above lip_sdp (of {len(bounded)}).",
        "",
        "Share of the prior bound each design uses, lip_sdp / γ (median over the Fig. 2 rows per γ; "
        "`fig_tightness.png`):", "",
        "| γ | " + " | ".join(DESIGNS) + " |", "|---|" + "---|" * len(DESIGNS),
    ]
    used = (fig2.lip_sdp / fig2.gamma).groupby([fig2.gamma, fig2.method]).median().unstack()
    for g, row in used.iterrows():
        lines.append(f"| {g:g} | " + " | ".join(f"{row[m]:.3g}" for m in DESIGNS) + " |")
    val_lines, val_summary = comparison_tables(fig2, "val_mse", "noise")
    front_lines, front_summary = front_tables(fig2)
    test_lines, test_summary = comparison_tables(fig3, "test_mse", "test_noise")
    lines += [
        "", "## Best design per σ", "",
        "Each design's lowest mean validation loss over γ (its γ in brackets), the best design, and the "
        "designs the rule cannot tell from it (paired over seeds, each at its own best γ; `fig_val_vs_gamma.png`).",
        "", *best_designs(fig2),
        "", "## Does wm reach a lower validation loss at equal γ?", "",
        *val_summary, "", *val_lines,
        "## At equal certified constant?", "",
        "The best validation loss a design reaches with a certified lip_sdp ≤ L, for budgets L on the γ grid "
        "(per seed: the minimum over the γ whose network's lip_sdp is within L·(1 + 1e-6); `fig_front.png`). "
        "Means over seeds, then wm − design.", "",
        *front_summary, "", *front_lines,
        "## Trained without noise, tested in noisy environments (the Fig. 3 protocol)", "",
        "Test loss, wm − design at equal γ per test σ (`fig_noisy_environments.png`).", "",
        *test_summary, "", *test_lines,
        "## Does validation predict test?", "",
        "Validation samples are held-out time blocks of the training trajectory (`data.val_split=blocks`, the "
        "middle block of every five), not the paper's random instants. Spearman's rank correlation across γ "
        "between each design's mean validation loss and its mean test loss (Fig. 2 protocol, tested at the "
        "training σ):", "",
        "| σ | " + " | ".join(DESIGNS) + " |", "|---|" + "---|" * len(DESIGNS),
        *agreement_rows(fig2), "",
    ]
    if timings:
        lines += ["## Cost", "", "Wall time of the last `python -m bench.designs` that ran the sweeps "
                  "(from `timings.csv`: each sweep's command line, and the total): " + ", ".join(f"{k} {v:.0f} s" for k, v in timings.items()) + ".", ""]
    path = out_dir / "REPORT.md"
    path.write_text("\n".join(lines).rstrip() + "\n")
    return path


def draw(ok: pd.DataFrame, out_dir: Path) -> None:
    fig2, fig3 = ok[ok.experiment == "designs"], ok[ok.experiment == "designs_fig3"]
    for figure in (fig_val_vs_gamma, fig_front, fig_tightness):
        figure(fig2, out_dir)
    fig_noisy_environments(fig3, out_dir)
