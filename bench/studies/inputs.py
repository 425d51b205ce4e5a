"""``python -m bench.inputs``: observers of systems with inputs, from scratch.

Runs ``conf/experiment/inputs.yaml`` (the mlp under every ``kkl.input_mode``: the four simulated
systems and the bioreactor, five input families at two amplitudes, 5 seeds), ``inputs_zero``
(the zero input), ``inputs_wm`` (wm at two prior bounds under ignore, filter and affine),
``inputs_kalman`` (ekf, ukf, their model driven by the input) and ``inputs_unseen`` (trained on
multisine, tested on chirp and steps), and writes under ``results/inputs/``: ``runs.csv``,
``fig_amplitude`` (test error against the input's amplitude, per mode), ``fig_chirp`` (an
estimated trajectory under a chirp never seen in training), ``timings.csv`` and ``REPORT.md``.

Every comparison is paired over seeds (the same data sets for every mode: the training and test
trajectories of a seed, system and input do not depend on the observer). wm's gamma is chosen per
cell and mode by the lowest mean validation loss, never by the test.
"""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402

from bench.studies.plot import save_figure, usable  # noqa: E402
from bench.studies.stats import counts, family_verdicts, loso_range, paired_test  # noqa: E402

EXPERIMENTS = ["inputs", "inputs_zero", "inputs_zero_aware", "inputs_wm", "inputs_kalman", "inputs_unseen"]
TAGS = ["inputs", "inputs_unseen"]
SYSTEMS = ["vanderpol", "duffing", "lorenz", "rossler", "bioreactor"]
MODES = ["ignore", "filter", "affine", "hyper"]
AWARE = MODES[1:]
KALMAN = ("ekf", "ukf")
BEST_AWARE = "the input-aware mode best by validation"  # the REPORT's name of the pseudo-mode "aware"
HYPERKKL_REDUCTION = 0.29  # HyperKKL's mean SMAPE reduction over non-zero input regimes
# Run apart (--only hyperkkl): HyperKKL's protocol on the suite; every row tagged hyperkkl.
APART = {"hyperkkl": (["hyperkkl", "hyperkkl_static"], ["hyperkkl"])}
REGIMES = ["zero", "constant", "sinusoid", "square"]
# HyperKKL's table as their repository's README gives it (steady-state SMAPE %, zero / constant /
# sinusoid / square input), by the suite's system names; their obs is a learned correction of the
# latent dynamics (here: affine), dyn input-conditioned maps (here: hyper).
HYPERKKL_TABLE = {
    "duffing_hyperkkl": {"autonomous": (19.3, 74.6, 37.1, 40.7), "obs": (5.6, 21.1, 22.7, 21.3),
                         "dyn": (8.2, 57.3, 29.7, 30.7)},
    "vanderpol_hyperkkl": {"autonomous": (17.7, 32.6, 20.2, 22.2), "obs": (5.3, 26.0, 15.5, 17.9),
                           "dyn": (5.0, 32.7, 18.8, 20.8)},
    "rossler_hyperkkl": {"autonomous": (64.9, 66.9, 64.8, 64.9), "obs": (64.4, 68.0, 66.5, 68.8),
                         "dyn": (52.7, 55.4, 53.5, 54.0)},
    "fitzhugh_nagumo": {"autonomous": (9.8, 61.4, 41.3, 45.0), "obs": (9.9, 42.1, 30.9, 32.5),
                        "dyn": (17.0, 54.6, 40.8, 44.5)},
}
THEIRS_OURS = {"autonomous": "ignore", "obs": "affine", "dyn": "hyper"}
# What still differs between HyperKKL's protocol (their configs/systems/*.yaml and src/ at commit
# c947972 of yehias21/HyperKKL) and the suite's run of it: (what, theirs, the suite's).
PROTOCOL_DIFFERENCES = [
    ("process noise", "add_noise: true in training also adds noise of std 0.01 to the state's derivative",
     "only the output's noise (std 0.01) in training; none in test, as theirs"),
    ("simulation", "RK4 at dt = 0.05, u averaged over each step", "LSODA, u in continuous time, sampled at 0.05"),
    ("their dyn", "a low-rank weight correction gated by the input's energy, on a base map frozen after an "
     "autonomous phase (equal to the static map at u = 0)", "hyper: an input-conditioned decoder trained jointly"),
    ("their obs", "a learned correction Phi(z, GRU(input window)) of the latent dynamics", "affine: Psi(z) u"),
    ("networks", "their widths (150-350 units, 2-3 hidden layers)", "the suite's (see conf/experiment/hyperkkl.yaml)"),
]


def main_grid(ok: pd.DataFrame) -> pd.DataFrame:
    """The rows tested on their training family (``experiment=inputs``), zero input included."""
    return ok[ok.experiment == "inputs"]


def with_labels(d: pd.DataFrame) -> pd.DataFrame:
    """``d`` with ``observer`` (mlp/wm/ekf/ukf + mode) and ``amp`` (the amplitude; 0 for zero)."""
    d = d.copy()
    mode = d["kkl.input_mode"].fillna("ignore")
    d["observer"] = np.where(d.method.isin(KALMAN), d.method, d.method + " " + mode)
    d["amp"] = d["input.amplitude"].fillna(0.0).astype(float)
    return d


def best_wm(d: pd.DataFrame) -> pd.DataFrame:
    """The rows with wm kept at each (system, input, amplitude, mode)'s gamma of least mean
    validation loss; every other observer's rows as they are."""
    wm = d[d.method == "wm"]
    keep = d[d.method != "wm"]
    if wm.empty:
        return keep
    keys = ["system", "input", "amp", "kkl.input_mode"]
    best = wm.groupby([*keys, "gamma"], dropna=False).val_mse.mean().reset_index()
    best = best.loc[best.groupby(keys, dropna=False).val_mse.idxmin()][[*keys, "gamma"]]
    return pd.concat([keep, wm.merge(best, on=[*keys, "gamma"])], ignore_index=True)


def cell_means(d: pd.DataFrame, value: str = "test_rmse") -> pd.DataFrame:
    """Mean of ``value`` over seeds per (system, input, amp) and observer (a wide table)."""
    return d.pivot_table(index=["system", "input", "amp"], columns="observer", values=value, aggfunc="mean")


def reductions(d: pd.DataFrame, base: str, other: str, value: str = "test_rmse") -> pd.DataFrame:
    """Per cell: the relative reduction 1 - other / base of the mean ``value``, the paired t-test
    over seeds (``test``, :class:`~bench.studies.stats.Paired`) and its verdicts (``lower``:
    ``other`` below ``base``) after Holm's correction over the cells (``verdict``) and alone
    (``verdict_raw``)."""
    rows = []
    for (system, family, amp), c in d.groupby(["system", "input", "amp"]):
        a = c[c.observer == other].set_index("seed")[value]
        b = c[c.observer == base].set_index("seed")[value]
        if a.empty or b.empty:
            continue
        rows.append({"system": system, "input": family, "amp": amp, "base": b.mean(), "other": a.mean(),
                     "reduction": 1.0 - a.mean() / b.mean(), "test": paired_test(a, b)})
    out = pd.DataFrame(rows)
    if len(out):
        out["verdict"], out["verdict_raw"] = family_verdicts(list(out.test))
    return out


def mean_text(r: pd.DataFrame, col: str = "reduction") -> str:
    """A mean relative change over cells, with its median and, over several systems, the range of
    the mean with each system left out: ``+12.3 % (median +8.0 %; leaving one system out +5.1 to +16.0 %)``."""
    lo, hi = loso_range(r[col], r.system)
    out = f"{100 * r[col].mean():+.1f} % (median {100 * r[col].median():+.1f} %"
    return out + (f"; leaving one system out {100 * lo:+.1f} to {100 * hi:+.1f} %)" if np.isfinite(lo) else ")")


def best_aware(d: pd.DataFrame, net: str = "mlp") -> pd.DataFrame:
    """Per cell, the rows of the input-aware mode of ``net`` with the least mean validation loss
    (labelled ``NET aware``)."""
    out = []
    for _, c in d.groupby(["system", "input", "amp"]):
        aware = c[c.observer.isin([f"{net} {m}" for m in AWARE])]
        if aware.empty:
            continue
        pick = aware.groupby("observer").val_mse.mean().idxmin()
        out.append(aware[aware.observer == pick].assign(observer=f"{net} aware", picked=pick.split()[-1]))
    return pd.concat(out, ignore_index=True) if out else d.iloc[:0]


def judge_conditioning(d: pd.DataFrame, amp: float) -> tuple[list[str], dict[str, float], list[str]]:
    """The REPORT's lines on whether input conditioning lowers the error against the static map,
    at amplitude ``amp``, the mean reductions by mode, and a table of them per system."""
    nz = d[(d.amp == amp) & (d.input != "zero")]
    nz = pd.concat([nz, best_aware(nz)], ignore_index=True)
    lines, means, per_system = [], {}, {}
    for mode in [*AWARE, "aware"]:
        r = reductions(nz, "mlp ignore", f"mlp {mode}")
        s = reductions(nz, "mlp ignore", f"mlp {mode}", "test_smape")
        if r.empty:
            continue
        means[mode] = float(r.reduction.mean())
        per_system[mode] = r.groupby("system").reduction.mean()
        label = f"{BEST_AWARE}, per cell" if mode == "aware" else f"`{mode}`"
        lines.append(f"| {label} | {mean_text(r)} | {100 * s.reduction.mean():+.1f} % | {counts(list(r.test))} |")
    table = pd.DataFrame(per_system)
    by_system = ["| system | " + " | ".join("best by validation" if m == "aware" else m for m in table.columns) + " |",
                 "|---|" + "---|" * len(table.columns)]
    by_system += [f"| {system} | " + " | ".join(f"{100 * v:+.1f} %" for v in row) + " |"
                  for system, row in table.reindex([s for s in SYSTEMS if s in table.index]).iterrows()]
    return lines, means, by_system


def lipschitz_lines(d: pd.DataFrame, zero: pd.DataFrame) -> list[str]:
    """wm (best gamma) against mlp, per mode: the mean relative difference of test RMSE over
    cells and the paired tests, beside the same at the zero input."""
    out = []
    driven = d[d.input != "zero"]  # the input cells only: the zero input has its own row
    for label, rows, mode in [("zero input", zero, "ignore"), *[(f"inputs, `{m}`", driven, m) for m in MODES[:3]]]:
        r = reductions(rows, f"mlp {mode}", f"wm {mode}")
        if r.empty:
            continue
        out.append(f"| {label} | {100 * r.reduction.mean():+.1f} % | {counts(list(r.test))} |")
    return out


def zero_input_lines(d: pd.DataFrame, amp: float) -> list[str]:
    """Each input-aware mode against the static map at the zero input (where the input can add
    nothing: what is left is the mode's own capacity, `inputs_zero_aware`) beside the same at
    amplitude ``amp`` over the non-zero families (capacity and input together)."""
    zero = d[d.input == "zero"]
    driven = d[(d.amp == amp) & (d.input != "zero")]
    out = []
    for mode in AWARE:
        r0 = reductions(zero, "mlp ignore", f"mlp {mode}")
        r1 = reductions(driven, "mlp ignore", f"mlp {mode}")
        if r0.empty or r1.empty:
            continue
        gap = r1.reduction.mean() - r0.reduction.mean()
        out.append(f"| `{mode}` | {100 * r0.reduction.mean():+.1f} % ({counts(list(r0.test))}) | "
                   f"{100 * r1.reduction.mean():+.1f} % ({counts(list(r1.test))}) | {100 * gap:+.1f} points |")
    return out


def summary_table(d: pd.DataFrame, amp: float) -> list[str]:
    means = cell_means(d[d.amp == amp])
    cols = [c for c in ["mlp ignore", "mlp filter", "mlp affine", "mlp hyper", "wm ignore", "wm filter",
                        "wm affine", "ekf", "ukf"] if c in means.columns]
    lines = ["| system | input | " + " | ".join(cols) + " |", "|---|---|" + "---|" * len(cols)]
    for (system, family, _), row in means.iterrows():
        lines.append(f"| {system} | {family} | " + " | ".join(f"{row[c]:.3g}" for c in cols) + " |")
    return lines


def unseen_lines(ok: pd.DataFrame, d: pd.DataFrame) -> list[str]:
    """Trained on multisine (amplitude 1): test RMSE on chirp and steps against the same
    observers tested on multisine."""
    u = with_labels(ok[ok.experiment == "inputs_unseen"])
    if u.empty:
        return []
    seen = d[(d.input == "multisine") & (d.amp == 1.0) & (d.method == "mlp")]
    lines = ["| system | mode | multisine (trained) | chirp | steps |", "|---|---|---|---|---|"]
    for system in SYSTEMS:
        for mode in MODES:
            s = seen[(seen.system == system) & (seen["kkl.input_mode"] == mode)].test_rmse.mean()
            cells = [u[(u.system == system) & (u["kkl.input_mode"] == mode) & (u.test_input == fam)].test_rmse.mean()
                     for fam in ("chirp", "steps")]
            if not all(np.isnan(v) for v in cells):
                lines.append(f"| {system} | {mode} | {s:.3g} | {cells[0]:.3g} | {cells[1]:.3g} |")
    return lines


def hyperkkl_rows(ok: pd.DataFrame) -> pd.DataFrame:
    """The suite's rows on HyperKKL's protocol with ``mode`` and ``regime``: ``ignore`` is the
    static map trained on the zero input (their "autonomous"), the others trained and tested on
    the regime."""
    h = ok[ok.experiment == "hyperkkl"].copy()
    if h.empty:
        return h
    h["mode"] = h["kkl.input_mode"].fillna("ignore")
    h["regime"] = np.where(h["mode"] == "ignore", h.test_input, h["input"])
    return h


def hyperkkl_cells(ok: pd.DataFrame, metric: str = "test_smape") -> pd.DataFrame:
    """The suite's mean test SMAPE (``metric``: either definition) over seeds per system, regime
    and mode on HyperKKL's protocol."""
    h = hyperkkl_rows(ok)
    if h.empty or metric not in h or h[metric].isna().all():
        return pd.DataFrame()
    return h.groupby(["system", "regime", "mode"])[metric].mean().unstack("mode")


SMAPES = {"test_smape": "norm-based, steady state (their scripts/evaluate.py)",
          "test_smape_component": "per component, the whole trajectory (their pipeline's evaluate_method)"}


def smape_scale(ok: pd.DataFrame) -> tuple[str, list[str]]:
    """Which SMAPE definition reproduces the scale of HyperKKL's table: per definition, the
    median over cells and designs of the suite's value over theirs; the one nearer 1 (in ratio)."""
    ratios = {}
    for metric in SMAPES:
        cells = hyperkkl_cells(ok, metric)
        r = [float(cells.loc[(system, regime)].get(THEIRS_OURS[k], np.nan)) / v[j]
             for system, table in HYPERKKL_TABLE.items() for k, v in table.items() for j, regime in enumerate(REGIMES)
             if len(cells) and (system, regime) in cells.index]
        r = [x for x in r if np.isfinite(x) and x > 0]
        if r:
            ratios[metric] = float(np.median(r))
    if not ratios:
        return "test_smape", []
    chosen = min(ratios, key=lambda m: abs(np.log(ratios[m])))
    lines = ["Both SMAPE definitions of their repository are columns of every row; the suite's value over theirs, "
             "median over every cell and design: " + "; ".join(f"`{m}` ({SMAPES[m]}) {ratios[m]:.2f}"
                                                               for m in ratios)
             + f". `{chosen}` reproduces their table's scale, and the comparison below is made on it."]
    return chosen, lines


def _order(means: dict[str, float], apart: dict[frozenset, str]) -> str:
    """Three designs by their mean, lowest first, joined by ``<`` where the paired test tells the
    neighbours apart and by ``≈`` where it does not."""
    keys = sorted(means, key=lambda k: (np.isnan(means[k]), means[k]))
    out = keys[0]
    for a, b in zip(keys, keys[1:]):
        out += (" < " if apart.get(frozenset((a, b))) else " ≈ ") + b
    return out


def hyperkkl_lines(ok: pd.DataFrame) -> list[str]:
    """Their table beside the suite's, cell by cell, and whether the ordering of the static map,
    the latent correction (obs / affine) and the conditioned maps (dyn / hyper) agrees. Theirs is
    an ordering of means (their table has no seeds); the suite's is decided by paired tests over
    seeds, Holm-corrected over every pair of every cell: a cell agrees when every pair the tests
    tell apart is in their order, and is a tie where some pair is not told apart."""
    h = hyperkkl_rows(ok)
    if h.empty:
        return []
    metric, lines_scale = smape_scale(ok)
    cells = hyperkkl_cells(ok, metric)
    pairs, tests = [], []
    for system in HYPERKKL_TABLE:
        for regime in REGIMES:
            c = h[(h.system == system) & (h.regime == regime)]
            for a, b in (("autonomous", "obs"), ("autonomous", "dyn"), ("obs", "dyn")):
                sa = c[c["mode"] == THEIRS_OURS[a]].set_index("seed")[metric]
                sb = c[c["mode"] == THEIRS_OURS[b]].set_index("seed")[metric]
                if len(sa) and len(sb):
                    pairs.append((system, regime, a, b))
                    tests.append(paired_test(sa, sb))
    verdicts = dict(zip(pairs, family_verdicts(tests)[0]))
    lines = [*lines_scale, "", "| system | regime | theirs: autonomous / obs / dyn | suite: ignore / affine / hyper | "
             "suite: filter | order, theirs | order, suite (paired tests) | agrees |", "|---|---|---|---|---|---|---|---|"]
    tally = {"yes": 0, "tie": 0, "no": 0}
    below = {k: [0, 0] for k in ("obs", "dyn")}  # non-zero cells where theirs and the suite's agree on "below the static map"
    for system, table in HYPERKKL_TABLE.items():
        for j, regime in enumerate(REGIMES):
            if (system, regime) not in cells.index:
                continue
            ours = cells.loc[(system, regime)]
            theirs = {k: v[j] for k, v in table.items()}
            mine = {k: float(ours.get(THEIRS_OURS[k], np.nan)) for k in theirs}
            apart, agree = {}, "yes"
            for (sy, rg, a, b), v in verdicts.items():
                if (sy, rg) != (system, regime):
                    continue
                apart[frozenset((a, b))] = v != "no difference"
                if v == "no difference":
                    agree = "tie" if agree == "yes" else agree
                elif (v == "lower") != (theirs[a] < theirs[b]):
                    agree = "no"
            tally[agree] += 1
            for k in below if regime != "zero" else ():
                below[k][0] += (theirs[k] < theirs["autonomous"]) == (mine[k] < mine["autonomous"])
                below[k][1] += 1
            lines.append(f"| {system} | {regime} | {' / '.join(f'{theirs[k]:.1f}' for k in theirs)} | "
                         f"{' / '.join(f'{mine[k]:.1f}' for k in mine)} | {float(ours.get('filter', np.nan)):.1f} | "
                         f"{' < '.join(sorted(theirs, key=theirs.get))} | {_order(mine, apart)} | {agree} |")
    total = sum(tally.values())
    lines += ["", f"The ordering of the three agrees in {tally['yes']} of {total} cells, is contradicted by a "
                  f"paired test in {tally['no']}, and is a tie (some pair not told apart over the seeds) in "
                  f"{tally['tie']} (suite's names: autonomous = ignore, obs = affine, dyn = hyper)."]
    if below["obs"][1]:
        lines[-1] += (" Whether a conditioned design's mean is below the static map's in a non-zero regime agrees in "
                      f"{below['obs'][0]} of {below['obs'][1]} cells for obs / affine and in {below['dyn'][0]} of "
                      f"{below['dyn'][1]} for dyn / hyper.")
    return lines


def fig_amplitude(ok: pd.DataFrame, out_dir: Path) -> list[Path]:
    d = best_wm(with_labels(main_grid(ok)))
    systems = [s for s in SYSTEMS if s in set(d.system)]
    if not systems:
        return []
    fig, axes = plt.subplots(1, len(systems), figsize=(3.4 * len(systems), 3.4), squeeze=False)
    for ax, system in zip(axes[0], systems):
        s = d[(d.system == system) & (d.input != "zero")]
        for obs, style in [*[(f"mlp {m}", "-") for m in MODES], ("wm filter", "--"), ("ekf", ":")]:
            g = s[s.observer == obs].groupby("amp").test_rmse.mean()
            if len(g):
                ax.plot(g.index, g.values, style, marker="o", label=obs)
        ax.set(title=system, xlabel="input amplitude", yscale="log")
    axes[0][0].set(ylabel="test RMSE (mean over families, seeds)")
    axes[0][-1].legend(fontsize=7)
    fig.suptitle("systems with inputs: error against the input's amplitude, per observer mode", y=1.04)
    return save_figure(fig, out_dir, "fig_amplitude")


def fig_chirp(ok: pd.DataFrame, out_dir: Path, system: str = "vanderpol") -> list[Path]:
    """The first test trajectory of seed 0 under a chirp (trained on multisine), each mode's
    estimate of the unmeasured state (``estimates.npz`` of the runs)."""
    u = ok[(ok.experiment == "inputs_unseen") & (ok.system == system) & (ok.seed == 0) & (ok.test_input == "chirp")]
    if u.empty:
        return []
    fig, axes = plt.subplots(2, 1, figsize=(11, 5.5), sharex=True)
    drawn = False
    for _, row in u.sort_values("kkl.input_mode").iterrows():
        path = Path(row.run_dir) / "estimates.npz"
        if not path.exists():
            continue
        with np.load(path) as f:
            t, x, x_hat, k = f["t"], f["x"], f["x_hat"], int(f["k_burn"])
            inp = f["u"] if "u" in f else None
        if not drawn:
            axes[0].plot(t[k:], x[k:, 1], "k", lw=1.4, label="true x2")
            if inp is not None:
                axes[1].plot(t[k:], inp[k:, 0], "k", lw=0.8)
            drawn = True
        axes[0].plot(t[k:], x_hat[k:, 1], lw=0.9, label=f"mlp {row['kkl.input_mode']}")
    axes[0].set(ylabel="x2 (not measured)", title=f"{system}: trained on multisine, tested on a chirp")
    axes[1].set(ylabel="u (chirp)", xlabel="time")
    axes[0].legend(fontsize=8, ncol=5)
    return save_figure(fig, out_dir, "fig_chirp")


def draw(ok: pd.DataFrame, out_dir: Path) -> None:
    ok = usable(ok)  # a run flagged diverged is counted in the REPORT, not averaged
    fig_amplitude(ok, out_dir)
    fig_chirp(ok, out_dir)


def report(out_dir: Path, df: pd.DataFrame, timings: dict[str, float]) -> None:
    ok = usable(df)  # a run flagged diverged is counted below, and averaged in only where said
    d = best_wm(with_labels(main_grid(ok)))
    zero = d[d.input == "zero"]
    amps = sorted(a for a in set(d.amp) if a > 0)
    high = max(amps) if amps else 1.0
    lines = ["# Observers of systems with inputs", "",
             "Written by `python -m bench.inputs` from `runs.csv` (figures beside it). The mlp under every "
             "`kkl.input_mode`, wm at its gamma of least validation loss per cell, and the EKF and UKF with the "
             "input in their model, on "
             f"{', '.join(s for s in SYSTEMS if s in set(d.system))}; input families "
             f"{', '.join(sorted(set(d.input) - {'zero'}))} at amplitudes {', '.join(f'{a:g}' for a in amps)} "
             f"and the zero input; {d.seed.nunique()} seeds. Every comparison is paired over seeds on the same "
             "data sets (paired t-test, level 0.05); a count of cells lower / same / higher is decided after Holm's "
             "correction over that line's cells (the uncorrected counts beside it where they differ); the modes are "
             "described in docs/inputs.md.", "",
             f"{len(df)} runs, {int((df.status == 'ok').sum())} ok."]
    if (df.status != "ok").any():
        bad = df[df.status != "ok"].groupby(["system", "status"]).size()
        lines.append("Failed: " + ", ".join(f"{s} {st} ({n})" for (s, st), n in bad.items()) + ".")
    lost = df[(df.status == "ok") & ~df.index.isin(ok.index)]
    if len(lost):
        lines.append(f"{len(lost)} runs flagged diverged (the `diverged` column, one rule for every observer; why "
                     "in their metrics.json), left out of every mean: " + ", ".join(f"{s} {m} ({n})" for (s, m), n in
                                                           lost.groupby(["system", "method"]).size().items()) + ".")
    total = timings.get("total")
    if total is not None:
        apart = f"; HyperKKL's benchmark, run apart, {timings['hyperkkl']:.0f} s" if "hyperkkl" in timings else ""
        lines.append(f"The study took {total:.0f} s from an empty work directory{apart} (`timings.csv`).")
    cond, means, by_system = judge_conditioning(d, high)
    lines += ["", f"## Does input conditioning lower the error? (amplitude {high:g}, non-zero families)", "",
              "Relative reduction of the mean test RMSE (and of SMAPE) against the static map (`mlp ignore`), "
              "averaged over the cells of every system and family (with the median over cells and the range of the "
              "mean when each system in turn is left out); cells where the mode is lower / no different / higher "
              "than ignore by the paired test, after Holm's correction over the line's cells.", "",
              "| mode | RMSE reduction | SMAPE reduction | cells lower / same / higher |", "|---|---|---|---|", *cond,
              "", "The RMSE reduction per system (mean over its families):", "", *by_system]
    if means:
        best_mode = max(means, key=means.get)
        name = BEST_AWARE if best_mode == "aware" else f"`{best_mode}`"
        lines += ["", f"The largest mean reduction is {100 * means[best_mode]:.1f} % ({name}). HyperKKL report a "
                  f"{100 * HYPERKKL_REDUCTION:.0f} % mean SMAPE reduction over their non-zero regimes (their systems "
                  "and protocol; `python -m bench.inputs --only hyperkkl` runs theirs on the suite)."]
    if len(df[(df.status == "ok") & ~df.index.isin(ok.index)]):  # the same means with the flagged runs in
        _, with_flagged, _ = judge_conditioning(best_wm(with_labels(main_grid(df[df.status == "ok"]))), high)
        if with_flagged:
            lines += ["", "With the flagged runs averaged in, the mean reductions are " + ", ".join(
                f"{100 * v:+.1f} % ({'best by validation' if m == 'aware' else m})" for m, v in with_flagged.items())
                + "."]
    control = zero_input_lines(d, high)
    if control:
        lines += ["", "## Capacity or input? The zero-input control", "",
                  "Each input-aware mode against the static map (`mlp ignore`) at the zero input, where the input "
                  "can add nothing (what remains is the mode's own capacity and training), beside the same over the "
                  f"non-zero families at amplitude {high:g}; the last column is what the input adds beyond the zero "
                  "input's difference. Mean relative reduction of test RMSE over cells (positive: the mode is "
                  "lower), cells lower / same / higher after Holm's correction.", "",
                  "| mode | zero input (capacity) | inputs (capacity and input) | the input's share |",
                  "|---|---|---|---|", *control]
    lip = lipschitz_lines(d, zero)
    if lip:
        lines += ["", "## Does the Lipschitz bound help more or less under inputs?", "",
                  "wm (gamma by validation) against the mlp: the mean relative reduction of test RMSE (negative: wm "
                  "is worse) and the paired tests' cells lower / same / higher.", "",
                  "| setting | reduction | cells |", "|---|---|---|", *lip]
    kal = []
    for f in KALMAN:
        r = reductions(pd.concat([d[(d.amp == high) & (d.input != "zero")],
                                  best_aware(d[(d.amp == high) & (d.input != "zero")])]), "mlp aware", f)
        if len(r):
            kal.append(f"| {f} | {100 * r.reduction.mean():+.1f} % | {(r.verdict == 'lower').sum()} of {len(r)} "
                       f"(uncorrected {(r.verdict_raw == 'lower').sum()}) |")
    if kal:
        lines += ["", "## Learned observers against the filters that know the model", "",
                  "The filter's mean test RMSE relative to the best input-aware mlp per cell (positive: the filter "
                  "is lower), and the cells where it is significantly lower after Holm's correction over the cells.", "",
                  "| filter | reduction | cells lower |", "|---|---|---|", *kal]
    unseen = unseen_lines(ok, d)
    if unseen:
        lines += ["", "## An input family never seen in training", "",
                  "Trained on multisine at amplitude 1, tested on it and on chirp and steps (test RMSE, mean over "
                  "seeds).", "", *unseen]
    peer = hyperkkl_lines(ok)
    if peer:
        lines += ["", "## HyperKKL's benchmark on the suite (`python -m bench.inputs --only hyperkkl`)", "",
                  "SMAPE (%, 100 test trajectories, mean over seeds) on their systems, regimes and grid "
                  "(conf/experiment/hyperkkl_data.yaml; the differences that remain are listed below), "
                  "beside the table of their repository's README. Their obs (a learned correction of the latent "
                  "dynamics) is set beside the suite's affine, their dyn beside hyper; the suite's filter has no "
                  "counterpart there. Their obs is switched off at the zero input, so it should equal their "
                  "autonomous map in the zero column, and their table does not. Their order is of their means (their "
                  "table has no seeds); the suite's is decided by paired tests over seeds, Holm-corrected over every "
                  "pair of every cell (≈: a pair the tests cannot tell apart).", "", *peer, "",
                  "What still differs from their protocol (their repository at commit c947972):", "",
                  "| | theirs | the suite's run |", "|---|---|---|",
                  *(f"| {what} | {theirs} | {ours} |" for what, theirs, ours in PROTOCOL_DIFFERENCES)]
    lines += ["", f"## Test RMSE per cell (amplitude {high:g}; mean over seeds)", "", *summary_table(d, high), ""]
    (out_dir / "REPORT.md").write_text("\n".join(lines))
