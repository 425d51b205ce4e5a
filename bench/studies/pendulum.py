"""``python -m bench.pendulum``: the experimental double pendulum study, from scratch.

Runs ``conf/experiment/pendulum.yaml`` (wm over gamma, trained on pieces 1-20 of the recording
and on the identified model), ``pendulum_nets.yaml`` (mlp and every Lipschitz design),
``pendulum_model.yaml`` (the mlp on the model), ``pendulum_kalman.yaml`` (ekf, ukf through
the model), all tested on pieces 21-26, ``pendulum_energy.yaml`` (the mlp on an interleaved
split, one test piece per energy level) and ``pendulum_fold1..4.yaml`` (the rotated split: each
block of five pieces of 1-20 tested in turn, the learned designs trained on the other 21), and writes under ``results/double_pendulum/``: ``runs.csv``,
``fig_test_piece`` (measured and estimated states on a test piece), ``fig_ratio_per_state``
(each method's error ratio per state), ``fig_gamma`` (wm's error against gamma),
``fig_energy`` (each test piece's error against its mechanical energy), ``timings.csv`` and
``REPORT.md``.

"Best" is chosen without the test pieces: the lowest mean validation loss (held-out time blocks of
the training pieces). Every ratio divides a test RMSE by the constant predictor's (the training
pieces' mean state), whatever the observer was trained on.
"""

from __future__ import annotations

import json
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402

from bench.studies.plot import band, example_runs, save_figure  # noqa: E402
from bench.studies.stats import family_verdicts, paired_test, rank_correlation, val_test_agreement  # noqa: E402

FOLD_EXPERIMENTS = [f"pendulum_fold{k}" for k in range(1, 5)]  # the rotated split (test pieces 1-5, ..., 16-20)
EXPERIMENTS = ["pendulum", "pendulum_nets", "pendulum_model", "pendulum_kalman", "pendulum_energy", *FOLD_EXPERIMENTS]
COLLECTED = ["pendulum", "pendulum_energy", "pendulum_folds"]  # the rows' experiment tags the study reads
FOLD_GAMMAS = (10.0, 100.0)  # the bounded designs' gammas in every fold, chosen between by validation
STATES = ("phi1", "phi2", "dphi1", "dphi2")
ESTIMATED = STATES[1:]  # phi1 is the output
TARGETS = {"phi2": 0.6, "dphi1": 0.35, "dphi2": 0.5}  # the ratios the best learned observer must reach
TEST_PIECE = 23  # drawn in fig_test_piece
KALMAN = ("ekf", "ukf")


def main_split(ok: pd.DataFrame) -> pd.DataFrame:
    return ok[ok.experiment == "pendulum"]


def ratios(d: pd.DataFrame) -> pd.DataFrame:
    """Each row's per-state ratio of test RMSE to the constant predictor's."""
    return pd.DataFrame({s: d[f"rmse_{s}"] / d[f"trivial_rmse_{s}"] for s in STATES})


def best_gamma(ok: pd.DataFrame, train_on: str) -> float | None:
    """The gamma of the main split's wm runs trained on ``train_on`` with the lowest mean val_mse."""
    wm = main_split(ok)
    wm = wm[(wm.method == "wm") & (wm["data.train_on"] == train_on)]
    return None if wm.empty else float(wm.groupby("gamma").val_mse.mean().idxmin())


def configurations(ok: pd.DataFrame) -> list[tuple[str, str, pd.DataFrame]]:
    """The main split's (label, trained on, rows): every method per training source, wm at its
    best gamma by validation."""
    out = []
    main = main_split(ok)
    main = main.assign(params=main["method.params"].fillna("") if "method.params" in main else "")
    for (method, train_on, params), d in main.groupby(["method", "data.train_on", "params"], dropna=False):
        label = f"{method} ({params} parameters)" if params else method
        if method == "wm":
            gamma = best_gamma(ok, train_on)
            d, label = d[d.gamma == gamma], f"wm (gamma={gamma:g})"
        out.append((label, "model (filter)" if method in KALMAN else train_on, d))
    return out


def summary(ok: pd.DataFrame) -> pd.DataFrame:
    rows = []
    for label, train_on, d in configurations(ok):
        r = ratios(d)
        row = {"method": label, "trained on": train_on, "runs": len(d), "val_mse": d.val_mse.mean(),
               "lip": d.lip_sdp.mean() if d.lip_sdp.notna().any() else np.nan}
        for s in STATES:
            row[s], row[f"{s}_sd"], row[f"{s}_ratio"] = d[f"rmse_{s}"].mean(), d[f"rmse_{s}"].std(ddof=0), r[s].mean()
        rows.append(row)
    return pd.DataFrame(rows)


def best_learned(table: pd.DataFrame) -> pd.Series:
    """The learned observer (trained on the recording) of lowest mean validation loss."""
    learned = table[table["trained on"] == "recordings"]
    return learned.loc[learned.val_mse.idxmin()]


# --- the rotated split: the verdicts on other test pieces --------------------------------------
def _fold_label(test_files: object) -> str:
    pieces = _pieces(test_files)
    return f"{min(pieces)}-{max(pieces)}" if pieces else "?"


def fold_rows(ok: pd.DataFrame) -> pd.DataFrame:
    """The learned designs trained on the recording, per fold: the rotated split's runs and the
    main split's (test pieces 21-26) at the folds' gammas; ``fold`` names the test pieces and
    ``ratio`` is the mean over the estimated states of RMSE / the constant predictor's."""
    d = ok[ok.experiment.isin(["pendulum_folds", "pendulum"]) & (ok["data.train_on"] == "recordings")
           & ~ok.method.isin(KALMAN)]
    d = d[d.gamma.isna() | d.gamma.isin(FOLD_GAMMAS) | d.method.isin(["mlp", "pon"])].copy()
    if d.empty:
        return d.assign(fold=[], ratio=[])
    d["fold"] = "21-26"  # the main split's (the system's default test pieces)
    rotated = d.experiment == "pendulum_folds"
    d.loc[rotated, "fold"] = d.loc[rotated, "data.test_files"].map(_fold_label)
    d["ratio"] = ratios(d)[list(ESTIMATED)].mean(axis=1)
    return d


def fold_table(ok: pd.DataFrame) -> tuple[pd.DataFrame, dict[str, list[str]]]:
    """Per design (a bounded one at the gamma of lowest mean validation loss in each fold) and
    fold, the mean ratio over seeds; and per fold each design's verdict against the mlp (paired
    over seeds on the test loss, Holm over the fold's designs)."""
    d = fold_rows(ok)
    folds = sorted(d.fold.unique(), key=lambda f: int(f.split("-")[0])) if len(d) else []
    table: dict[str, dict[str, float]] = {}
    verdicts: dict[str, list[str]] = {}
    for fold in folds:
        f = d[d.fold == fold]
        chosen = {}
        for method, g in f.groupby("method"):
            if g.gamma.notna().any() and method not in ("mlp", "pon"):
                g = g[g.gamma == g.groupby("gamma").val_mse.mean().idxmin()]
            chosen[method] = g.drop_duplicates("seed")
        for method, g in chosen.items():
            table.setdefault(method, {})[fold] = g.ratio.mean()
        if "mlp" not in chosen:
            continue
        others = [m for m in chosen if m != "mlp"]
        mlp = chosen["mlp"].set_index("seed").test_mse
        tests = [paired_test(chosen[m].set_index("seed").test_mse, mlp) for m in others]
        for method, verdict in zip(others, family_verdicts(tests)[0]):
            verdicts.setdefault(method, []).append(verdict)
    return pd.DataFrame(table).T.reindex(columns=folds), verdicts


# --- scoring piece by piece (the energy question) ---------------------------------------------
def per_piece(run_dir: Path, pieces: list[int], train_pieces: list[int]) -> pd.DataFrame:
    """A run's observer on each of ``pieces`` (warmed up on the burn-in before it, as in the
    runs): per piece, each state's RMSE ratio to the constant predictor of ``train_pieces``, and
    the piece's mean mechanical energy."""
    from bench.data.datasets import recording_runs
    from bench.pipeline.estimate import load_run

    spec, observer = load_run(run_dir)
    system = spec.system
    k = int(round(spec.data.burn_in / spec.data.dt))
    x_mean = np.concatenate([r.x[k:] for r in recording_runs(system, train_pieces, k)]).mean(axis=0)
    runs = recording_runs(system, pieces, k)
    T = min(len(r.t) for r in runs)
    t = np.stack([r.t[:T] for r in runs])
    x = np.stack([r.x[:T] for r in runs])
    x_hat = observer.estimate(t, system.h(x))
    rows = []
    for i, r in enumerate(runs):
        err = system.state_error(x_hat[i, k:], x[i, k:])
        triv = system.state_error(np.broadcast_to(x_mean, x[i, k:].shape), x[i, k:])
        rmse, base = np.sqrt(np.mean(err ** 2, axis=0)), np.sqrt(np.mean(triv ** 2, axis=0))
        rows.append({"piece": r.numbers[0], "energy": float(system.energy(x[i, k:]).mean()),
                     **{s: float(v / b) for s, v, b in zip(STATES, rmse, base)},
                     **{f"rmse_{s}": float(v) for s, v in zip(STATES, rmse)}})
    return pd.DataFrame(rows)


def _pieces(value: object) -> list[int]:
    """A ``data.*_files`` cell of runs.csv (written as a JSON list) as piece numbers."""
    return [int(v) for v in (json.loads(value) if isinstance(value, str) else value)]


def energy_table(ok: pd.DataFrame) -> pd.DataFrame:
    """Per test piece of the energy split: the ratios of the mlp (each seed) and of the EKF
    trained for the main split (it learns nothing from the pieces: only its initial guess is the
    training pieces' mean)."""
    e = ok[ok.experiment == "pendulum_energy"]
    frames = []
    for _, row in e.iterrows():
        d = per_piece(Path(row.run_dir), _pieces(row["data.test_files"]), _pieces(row["data.train_files"]))
        frames.append(d.assign(method=row.method, seed=row.seed))
    ekf = main_split(ok)[main_split(ok).method == "ekf"]
    if "method.params" in ekf:  # the filter as the system runs it by default
        ekf = ekf[ekf["method.params"].fillna("identified") == "identified"]
    if len(e) and len(ekf):
        pieces = _pieces(e["data.test_files"].iloc[0])
        d = per_piece(Path(ekf.run_dir.iloc[0]), pieces, _pieces(ekf["data.train_files"].iloc[0]))
        frames.append(d.assign(method="ekf", seed=0))
    return pd.concat(frames, ignore_index=True) if frames else pd.DataFrame()


def energy_trend(table: pd.DataFrame, method: str, prefix: str = "") -> tuple[float, float]:
    """Spearman's rank correlation (and its p-value) between a piece's energy and the method's
    mean over the estimated states of its ratio (``prefix`` "rmse_": of its RMSE), over the test
    pieces (means over seeds)."""
    cols = [prefix + s for s in ESTIMATED]
    d = table[table.method == method].groupby("piece")[[*cols, "energy"]].mean()
    return rank_correlation(d.energy.to_numpy(), d[cols].mean(axis=1).to_numpy())


def validation_agreement(ok: pd.DataFrame, train_on: str) -> tuple[float, float, int]:
    """Spearman's rank correlation across gamma between wm's mean validation and test loss, its
    exact p-value and the number of gammas."""
    wm = main_split(ok)
    return val_test_agreement(wm[(wm.method == "wm") & (wm["data.train_on"] == train_on)])


# --- figures -----------------------------------------------------------------------------------
def fig_test_piece(ok: pd.DataFrame, out_dir: Path) -> list[Path]:
    """Measured and estimated phi2, dphi1, dphi2 over a test piece (seed 0's runs)."""
    from bench.data.datasets import recording_runs
    from bench.pipeline.estimate import load_run

    picks = example_runs(main_split(ok), best_gamma(ok, "recordings"))
    fig, axes = plt.subplots(3, 1, figsize=(11, 7.5), sharex=True)
    drawn = False
    for label, run_dir in picks:
        spec, observer = load_run(run_dir)
        k = int(round(spec.data.burn_in / spec.data.dt))
        run, = recording_runs(spec.system, [TEST_PIECE], k)
        x_hat = observer.estimate(run.t[None], spec.system.h(run.x)[None])[0]
        t = run.t - run.t[k]
        if not drawn:
            for ax, i in zip(axes, (1, 2, 3)):
                ax.plot(t[k:], run.x[k:, i], "k", lw=1.4, label="measured")
            drawn = True
        for ax, i in zip(axes, (1, 2, 3)):
            ax.plot(t[k:], x_hat[k:, i], lw=0.9, label=label)
    for ax, name in zip(axes, ("phi2 [rad]", "dphi1 [rad/s]", "dphi2 [rad/s]")):
        ax.set(ylabel=name)
    axes[0].set(title=f"test piece {TEST_PIECE}: the outer arm and both rates from the inner angle phi1 alone")
    axes[-1].set(xlabel="time into the piece [s]")
    axes[0].legend(fontsize=8, ncol=4)
    return save_figure(fig, out_dir, "fig_test_piece")


def fig_ratio_per_state(ok: pd.DataFrame, out_dir: Path) -> list[Path]:
    table = summary(ok)
    labels = [f"{r['method']}\n({r['trained on']})" for _, r in table.iterrows()]
    fig, ax = plt.subplots(figsize=(max(9, 1.1 * len(table)), 4.4))
    width = 0.27
    pos = np.arange(len(table))
    for j, s in enumerate(ESTIMATED):
        ax.bar(pos + (j - 1) * width, table[f"{s}_ratio"], width, label=s)
    for s, v in TARGETS.items():
        ax.axhline(v, lw=0.6, ls=":", color=f"C{ESTIMATED.index(s)}")
    ax.set(yscale="log", ylabel="test RMSE / constant predictor's", xticks=pos,
           title="double pendulum, test pieces 21-26: each method's error ratio per state (dotted: the targets)")
    ax.set_xticklabels(labels, fontsize=7, rotation=25, ha="right")
    ax.legend(fontsize=8)
    return save_figure(fig, out_dir, "fig_ratio_per_state")


def fig_gamma(ok: pd.DataFrame, out_dir: Path) -> list[Path]:
    m = main_split(ok)
    fig, axes = plt.subplots(1, 3, figsize=(14, 3.6))
    for ax, s in zip(axes, ESTIMATED):
        for train_on, style in (("recordings", "-"), ("model", "--")):
            wm = m[(m.method == "wm") & (m["data.train_on"] == train_on)]
            if len(wm):
                band(ax, wm.assign(ratio=wm[f"rmse_{s}"] / wm[f"trivial_rmse_{s}"]), "gamma", "ratio", ls=style,
                     label=f"wm, trained on {train_on}")
        for method, color in (("mlp", "C2"), ("ekf", "C4")):
            d = m[(m.method == method) & (m["data.train_on"] == "recordings")]
            if method == "ekf" and "method.params" in d:
                d = d[d["method.params"] == "identified"]
            if len(d):
                ax.axhline((d[f"rmse_{s}"] / d[f"trivial_rmse_{s}"]).mean(), color=color, ls=":", label=method)
        ax.set(xscale="log", yscale="log", xlabel="prior bound gamma", title=f"{s}: test RMSE / constant predictor's")
    axes[0].legend(fontsize=7)
    fig.suptitle("double pendulum, test pieces 21-26 (5 seeds: mean, min-max band)")
    return save_figure(fig, out_dir, "fig_gamma")


def fig_energy(energy: pd.DataFrame, out_dir: Path) -> list[Path]:
    fig, axes = plt.subplots(1, 3, figsize=(14, 3.6))
    for ax, s in zip(axes, ESTIMATED):
        for method, d in energy.groupby("method"):
            g = d.groupby("piece")[[s, "energy"]].mean()
            ax.plot(g.energy, g[s], marker="o", label=method)
        ax.set(xscale="log", yscale="log", xlabel="piece's mean energy [J]", title=f"{s}: RMSE / constant predictor's")
    axes[0].legend(fontsize=8)
    fig.suptitle("double pendulum, energy split: test pieces 5, 10, 15, 20, 25 (mean over seeds)")
    return save_figure(fig, out_dir, "fig_energy")


def draw(ok: pd.DataFrame, out_dir: Path) -> None:
    fig_test_piece(ok, out_dir)
    fig_ratio_per_state(ok, out_dir)
    fig_gamma(ok, out_dir)
    energy = energy_table(ok)
    if len(energy):
        fig_energy(energy, out_dir)
        energy.round(6).to_csv(out_dir / "energy.csv", index=False)


# --- the report ---------------------------------------------------------------------------------
def _cell(r: pd.Series, s: str) -> str:
    return f"{r[s]:.3g} ± {r[s + '_sd']:.2g} ({r[s + '_ratio']:.2f})"


def fold_lines(ok: pd.DataFrame) -> list[str]:
    """The REPORT's section on the rotated split (nothing without its runs)."""
    table, verdicts = fold_table(ok)
    if table.shape[1] < 2:
        return []
    folds = list(table.columns)
    lines = ["", "## Do the verdicts hold on other test pieces?", "",
             f"The rotated split trains on 21 pieces and tests on the other five, in {len(folds) - 1} "
             f"{'fold' if len(folds) == 2 else 'folds'} (test "
             f"pieces {', '.join(folds[:-1])}), beside the main split (21-26): the mlp, pon, and wm, sn, orth and "
             f"aol at gamma {' or '.join(f'{g:g}' for g in FOLD_GAMMAS)} (chosen per fold by validation). Mean "
             "ratio over phi2, dphi1, dphi2 and the seeds, per fold; the spread over folds; and each design's "
             "verdicts against the mlp over the folds (paired over seeds on the test loss, Holm over a fold's "
             "designs): lower / no difference / higher.", "",
             "| design | " + " | ".join(f"test {f}" for f in folds) + " | mean over folds | range | vs mlp |",
             "|---|" + "---|" * (len(folds) + 3)]
    order = ["mlp"] + sorted(m for m in table.index if m != "mlp")
    for method in [m for m in order if m in table.index]:
        row = table.loc[method]
        v = verdicts.get(method, [])
        said = " / ".join(str(sum(x == k for x in v)) for k in ("lower", "no difference", "higher")) if v else "-"
        lines.append(f"| {method} | " + " | ".join("-" if pd.isna(row[f]) else f"{row[f]:.2f}" for f in folds)
                     + f" | {row.mean():.2f} | {row.min():.2f}-{row.max():.2f} | {said} |")
    best = table.mean(axis=1).idxmin()
    lines += ["", f"- Lowest mean ratio over the folds: {best} ({table.loc[best].mean():.2f}); the main split's "
              f"lowest: {table[folds[-1]].idxmin()} ({table[folds[-1]].min():.2f})."]
    return lines


def write_report(out_dir: Path, df: pd.DataFrame, seconds: dict[str, float]) -> None:
    ok = df[df.status == "ok"]
    failed = df[df.status != "ok"]
    table = summary(ok)
    m = main_split(ok)
    lines = ["# The experimental double pendulum: observers on a chaotic recording", "",
             "Written by `python -m bench.pendulum` from `runs.csv`. One free-swing recording at 1 kHz "
             "(Kaheman et al. 2022), 26 consecutive pieces of 2.667 s; output y = phi1 (the inner "
             "encoder); training pieces 1-20, test pieces 21-26, run as one signal (the filters warm up "
             "on the 0.5 s before the first test piece, so the test pieces are scored whole). Mean over "
             "seeds (spread: standard deviation); ratio = RMSE / the constant predictor's (the training "
             "pieces' mean state), the same yardstick for every row, whatever it was trained on. wm is "
             "shown at its gamma of lowest mean validation loss; validation samples are held-out time "
             "blocks of the training pieces (`data.val_split=blocks`), never the test pieces. The networks "
             "see standardized filter states and learn standardized states (`method.scale_inputs`, "
             "`method.scale_states`: this system's defaults), so gamma bounds the standardized map; "
             "`lip` is the certified constant (LipSDP) of the saved network in physical units.", "",
             f"Rows: {len(df)} ({len(failed)} failed).", "",
             "| method | trained on | runs | val_mse | lip | " + " | ".join(f"RMSE {s} (ratio)" for s in STATES) + " |",
             "|---|---|---|---|---|" + "---|" * len(STATES)]
    for _, r in table.iterrows():
        lip = f"{r['lip']:.3g}" if np.isfinite(r["lip"]) else "-"
        lines.append(f"| {r['method']} | {r['trained on']} | {r['runs']} | {r['val_mse']:.3g} | {lip} | "
                     + " | ".join(_cell(r, s) for s in STATES) + " |")
    triv = {s: m[f"trivial_rmse_{s}"].iloc[0] for s in STATES} if len(m) else {}
    lines += ["", "Constant predictor on the test pieces: " + ", ".join(f"{s} {v:.3g}" for s, v in triv.items()) + "."]

    best = best_learned(table)
    lines += ["", "## The target: the best learned observer by validation", "",
              f"Of the observers trained on the recording, **{best['method']}** has the lowest mean validation "
              f"loss ({best['val_mse']:.3g}). Its test ratios against the targets:", ""]
    for s, target in TARGETS.items():
        v = best[f"{s}_ratio"]
        lines.append(f"- {s}: {v:.2f} (target {target}): {'reached' if v <= target else 'not reached'}")

    kal = table[table["trained on"] == "model (filter)"]
    learned = table[table["trained on"] == "recordings"]
    lines += ["", "## How close do learned observers come to a filter with an excellent model?", ""]
    if len(kal) and len(learned):
        own = kal[kal.method.str.contains("identified")]
        ek = (own if len(own) else kal).iloc[(own if len(own) else kal)[[f"{s}_ratio" for s in ESTIMATED]]
                                            .mean(axis=1).argmin()]
        lines.append(f"The identified model tracks the recording within 0.014 rad over 1 s (the system's model "
                     f"check), and the best model-based filter on parameters identified on the training pieces "
                     f"alone, {ek['method']}, reaches ratios "
                     + ", ".join(f"{s} {ek[s + '_ratio']:.3f}" for s in ESTIMATED) + ". The best learned "
                     f"observer by validation ({best['method']}) reaches "
                     + ", ".join(f"{s} {best[s + '_ratio']:.2f}" for s in ESTIMATED) + ": "
                     + ", ".join(f"{best[s + '_ratio'] / ek[s + '_ratio']:.0f}x" for s in ESTIMATED)
                     + " the filter's error. The learned observers know neither the model nor the noise; "
                     "the filters know the model, with q and r_floor chosen on the training pieces' validation "
                     "loss (`method_defaults` of the system). The model's published parameters are the ones Kaheman "
                     "et al. estimated on pieces 1-26, their identification set, which holds the test pieces 21-26: "
                     "through them the model has seen the test pieces, which no learned observer has "
                     "(`systems/recordings/double_pendulum/SOURCE.md`). So the filters' default here is parameters "
                     "identified on the training pieces 1-20 alone (`method.params=identified`, "
                     "`methods/param_fit.py`); the table gives both.")
        pub = kal[kal.method.str.contains("published")]
        if len(pub) and len(own):
            lines.append("")
            lines.append("Published against identified parameters (mean ratio over the estimated states): "
                         + "; ".join(f"{r['method']} {np.mean([r[s + '_ratio'] for s in ESTIMATED]):.3f}"
                                     for _, r in pd.concat([pub, own]).iterrows()) + ".")

    lines += ["", "## Does learning on the model transfer to the hardware?", ""]
    pairs = []
    for method in ("wm", "mlp"):
        rec = [r for _, r in table.iterrows() if r["method"].startswith(method) and r["trained on"] == "recordings"]
        mod = [r for _, r in table.iterrows() if r["method"].startswith(method) and r["trained on"] == "model"]
        if rec and mod:
            pairs.append((rec[0], mod[0]))
    for rec, mod in pairs:
        lines.append(f"- {mod['method']} trained on the model: ratios "
                     + ", ".join(f"{s} {mod[s + '_ratio']:.2f}" for s in ESTIMATED)
                     + f"; {rec['method']} trained on the recording: "
                     + ", ".join(f"{s} {rec[s + '_ratio']:.2f}" for s in ESTIMATED) + ".")
    lines.append("The model's training trajectories start from recorded states at instants drawn from the training "
                 "pieces (20 trajectories of 3 s), so they carry the energies the hardware had.")

    wm = m[m.method == "wm"]
    model_wm = wm[wm["data.train_on"] == "model"]
    lines += ["", "## Does the Lipschitz bound matter on a chaotic real system?", "",
              "wm trained on the recording, per gamma (means over seeds):", "",
              "| gamma | " + " | ".join(f"{s} ratio" for s in ESTIMATED) + " | val_mse | lip |"
              + ("".join(f" {s} ratio (model) |" for s in ESTIMATED) if len(model_wm) else ""),
              "|---|" + "---|" * (len(ESTIMATED) + 2) + ("---|" * len(ESTIMATED) if len(model_wm) else "")]
    for g, d in wm.groupby("gamma"):
        rec, mod = d[d["data.train_on"] == "recordings"], d[d["data.train_on"] == "model"]
        rr, rm = ratios(rec).mean(), ratios(mod).mean()
        lines.append(f"| {g:g} | " + " | ".join(f"{rr[s]:.2f}" for s in ESTIMATED)
                     + f" | {rec.val_mse.mean():.3g} | {rec.lip_sdp.mean():.3g} |"
                     + ("".join(f" {rm[s]:.2f} |" for s in ESTIMATED) if len(model_wm) else ""))
    mlp = m[(m.method == "mlp") & (m["data.train_on"] == "recordings")]
    g_best = best_gamma(ok, "recordings")
    if len(mlp) and g_best is not None:
        wm_best = wm[(wm.gamma == g_best) & (wm["data.train_on"] == "recordings")]
        lines += ["", "Each design against the unconstrained mlp, paired over seeds (test loss difference ± its "
                  "standard error; paired t-test, 5 %, the verdict after Holm's correction over the designs, the "
                  "uncorrected p beside it), with its mean certified constant (LipSDP, physical units):", "",
                  "| design | test loss − mlp's | p | verdict | lip |", "|---|---|---|---|---|"]
        designs = [(f"wm (gamma={g_best:g})", wm_best)] + [
            (name, m[(m.method == name) & (m["data.train_on"] == "recordings")]) for name in ("pon", "sn", "orth", "aol")]
        shown = []
        for name, d in designs:
            if len(d) and d.gamma.notna().any() and not name.startswith("wm"):
                name = f"{name} (gamma={d.gamma.iloc[0]:g})"
            if len(d):
                shown.append((name, d, paired_test(d.set_index("seed").test_mse, mlp.set_index("seed").test_mse)))
        for (name, d, t), verdict in zip(shown, family_verdicts([t for *_, t in shown])[0]):
            lines.append(f"| {name} | {t.mean:.3g} ± {t.se:.2g} | {t.p:.2g} | {verdict} | {d.lip_sdp.mean():.3g} |")
        lines += [f"| mlp | 0 | - | - | {mlp.lip_sdp.mean():.3g} |", ""]
    for train_on in ("recordings", "model"):
        rho, p, n = validation_agreement(ok, train_on)
        if n < 3:
            continue
        lines.append(f"- Validation against test (wm trained on the {train_on}): Spearman's rank correlation across "
                     f"the {n} gammas between mean val_mse and mean test_mse: {rho:.2f} (exact p = {p:.2g}; "
                     "held-out time blocks).")

    lines += fold_lines(ok)
    energy_path = out_dir / "energy.csv"
    lines += ["", "## Is the error larger on low- or high-energy pieces?", ""]
    if energy_path.exists():
        energy = pd.read_csv(energy_path)
        lines += ["The energy split trains on 21 pieces and tests on pieces 5, 10, 15, 20 and 25 (the recording "
                  "loses energy to friction: their mean mechanical energies fall from "
                  f"{energy.energy.max():.3f} J to {energy.energy.min():.3f} J). Each piece is scored on its own "
                  "(warmed up on the 0.5 s before it). Per piece, the mean over the estimated states phi2, dphi1, "
                  "dphi2 and the seeds of the RMSE and of the ratio (RMSE / the constant predictor's on that piece, "
                  "whose spread shrinks with the energy):", "",
                  "| piece | energy [J] | " + " | ".join(f"{m} RMSE (ratio)" for m in sorted(energy.method.unique())) + " |",
                  "|---|---|" + "---|" * energy.method.nunique()]
        per = energy.assign(ratio=energy[list(ESTIMATED)].mean(axis=1),
                            rmse=energy[[f"rmse_{s}" for s in ESTIMATED]].mean(axis=1))
        ratio = per.pivot_table(index="piece", columns="method", values="ratio")
        rmse = per.pivot_table(index="piece", columns="method", values="rmse")
        e_of = per.groupby("piece").energy.mean()
        for piece in ratio.index:
            lines.append(f"| {piece} | {e_of[piece]:.3f} | " + " | ".join(
                f"{rmse.loc[piece, m]:.3g} ({ratio.loc[piece, m]:.2f})" for m in ratio.columns) + " |")
        lines.append("")
        for method in sorted(energy.method.unique()):
            parts = []
            for what, prefix in (("RMSE", "rmse_"), ("ratio", "")):
                rho, p = energy_trend(energy, method, prefix)
                if p < 0.05:
                    trend = "larger on high-energy pieces" if rho > 0 else "larger on low-energy pieces"
                else:
                    trend = f"no trend {len(energy.piece.unique())} pieces can show"
                parts.append(f"its {what} {rho:.2f} (exact p = {p:.2g}: {trend})")
            lines.append(f"- {method}: Spearman's rank correlation with the piece's energy, " + "; ".join(parts) + ".")
    lines += ["", "## Cost", "", "Each sweep's seconds and the study's total.", "", "| part | seconds |", "|---|---|"]
    lines += [f"| {k} | {v:.1f} |" for k, v in seconds.items()]
    (out_dir / "REPORT.md").write_text("\n".join(lines) + "\n")
