"""``python -m bench.labels``: the label budget, how many state labels each observer needs.

Runs ``conf/experiment/labels_*.yaml`` with the batched launcher: on the paper's Lorenz system,
Van der Pol, the reversed Duffing oscillator (``labels_data.yaml``: the systems' own training
data, m = 2000), the Qube and the double pendulum recordings (their studies' protocols), with the
states of only K of the training samples kept (``data.labels`` = 10, 30, 100, 300, 1000 or all;
the outputs of every instant remain), 5 seeds: the mlp, wm at gamma 3, 30, 300, kernel KKL
(``kernel``) and learning without the state (``kpca_kkl``: kernel PCA of the KKL states of every
instant, calibrated on the K labels). Writes under ``results/labels/``: ``runs.csv``,
``REPORT.md``, ``fig_labels.png`` (score against K), ``fig_certificates.png`` (certified
constant against validation loss, kernel and wm) and ``timings.csv``.

The yardstick is the leaderboard's score (the mean over the unmeasured states of test RMSE over
the constant predictor's). Choices on validation only (the validation samples keep their labels:
the selection rule is every method's): wm's gamma per (system, K) by mean validation loss; the
"supervised" observer of a cell is the one of mlp, wm and kernel of lowest mean validation loss.
Comparisons: paired t-tests over seeds, Holm over each question's family.
"""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402

from bench.studies.plot import save_figure  # noqa: E402
from bench.studies.selection import by_validation, mean_spread  # noqa: E402
from bench.studies.stats import family_verdicts, paired_test  # noqa: E402

GROUPS = ("sim", "qube", "pendulum")
EXPERIMENTS = [f"labels_{g}{part}" for g in GROUPS for part in ("", "_wm", "_kernel", "_edmd")]
SCORED = {"lorenz": ("x1", "x3"), "vanderpol": ("x2",), "duffing": ("x2",), "qube": ("alpha", "theta_dot", "alpha_dot"),
          "double_pendulum": ("phi2", "dphi1", "dphi2")}
SUPERVISED = ("mlp", "wm", "kernel")
ALL = "all"


def scored(ok: pd.DataFrame) -> pd.DataFrame:
    """The rows with their ``score`` and ``K`` (the label budget; ``all`` for every label)."""
    ok = ok.copy()
    ok["score"] = [np.mean([r[f"rmse_{s}"] / r[f"trivial_rmse_{s}"] for s in SCORED[r.system]])
                   for _, r in ok.iterrows()]
    labels = ok["data.labels"] if "data.labels" in ok else pd.Series(np.nan, index=ok.index)
    ok["K"] = [ALL if pd.isna(v) else str(int(v)) for v in labels]
    return ok


def budgets(ok: pd.DataFrame) -> list[str]:
    return sorted(set(ok.K), key=lambda k: (k == ALL, int(k) if k != ALL else 0))


def systems(ok: pd.DataFrame) -> list[str]:
    return [s for s in SCORED if s in set(ok.system)]


def chosen(d: pd.DataFrame, method: str) -> tuple[str, pd.DataFrame]:
    """A method's rows in a cell, wm at its gamma of lowest mean validation loss."""
    e = d[d.method == method]
    if method == "wm" and len(e):
        gamma = float(e.groupby("gamma").val_mse.mean().idxmin())
        return f"wm (gamma={gamma:g})", e[e.gamma == gamma]
    return method, e


def supervised(d: pd.DataFrame) -> tuple[str, pd.DataFrame] | None:
    """The cell's supervised observer of lowest mean validation loss."""
    return by_validation(d, SUPERVISED, chosen)


def trustworthiness_of(run_dir: Path, neighbours: int = 10, points: int = 500) -> float:
    """How well a kpca_kkl run's coordinates keep the true states' neighbourhoods (scikit-learn's
    ``trustworthiness``, 1 is perfect), over ``points`` training instants (every label's state, for
    scoring only: the coordinates never saw them)."""
    import dataclasses

    from sklearn.manifold import trustworthiness

    from bench.pipeline.data import dataset_for
    from bench.pipeline.estimate import load_run

    spec, observer = load_run(run_dir)
    spec = dataclasses.replace(spec, data=dataclasses.replace(spec.data, labels=None))
    data = dataset_for(spec)
    idx = np.linspace(0, len(data.x_train) - 1, min(points, len(data.x_train))).round().astype(int)
    coords = observer.coordinates(data.z_train[idx])
    return float(trustworthiness(data.x_train[idx], coords, n_neighbors=neighbours))


def write_report(out_dir: Path, df: pd.DataFrame, seconds: dict[str, float]) -> None:
    ok = add_trustworthiness(scored(df[df.status == "ok"]))
    ks = budgets(ok)
    lines = ["# How many state labels does an observer need?", "",
             "Written by `python -m bench.labels` from `runs.csv`. K: the training samples whose state is kept "
             "(`data.labels`; the outputs of every instant remain, and with them the filter states). Score: the "
             "mean over the unmeasured states of test RMSE over the constant predictor's (lower is better), mean ± "
             "spread over 5 seeds. The validation samples keep their labels (every method's selection rule). "
             "`kpca_kkl` learns its coordinates from the filter states of every training instant without a label "
             "and calibrates them on the K labels; the supervised observers train on the K labelled samples.", "",
             "## Score against the label budget", "",
             "| system | method | " + " | ".join(f"K={k}" for k in ks) + " |", "|---|---|" + "---|" * len(ks)]
    for system in systems(ok):
        d = ok[ok.system == system]
        for method in (*SUPERVISED, "kpca_kkl"):
            cells = []
            for k in ks:
                label, e = chosen(d[d.K == k], method)
                cells.append(mean_spread(e.set_index("seed").score) if len(e) else "-")
            lines.append(f"| {system} | {method}{' (gamma by validation)' if method == 'wm' else ''} | "
                         + " | ".join(cells) + " |")
    lines += ["", "## Below which K does learning without the state beat supervised learning?", "",
              "Per system and K: kpca_kkl against the supervised observer of lowest mean validation loss (mlp, wm at "
              "its gamma, kernel), paired over the seeds, Holm over the system's budgets.", ""]
    for system in systems(ok):
        d = ok[ok.system == system]
        tests, names = [], []
        for k in ks:
            sup = supervised(d[d.K == k])
            kp = d[(d.K == k) & (d.method == "kpca_kkl")]
            if sup is None or kp.empty:
                continue
            tests.append(paired_test(kp.set_index("seed").score, sup[1].set_index("seed").score))
            names.append((k, sup[0]))
        if not tests:
            continue
        verdicts, _ = family_verdicts(tests)
        below = [k for (k, _), v in zip(names, verdicts) if v == "lower"]
        lines.append(f"- **{system}**: kpca_kkl is significantly lower at K = {', '.join(below) if below else 'none'}; "
                     + "; ".join(f"K={k} against {s}: {v} ({t.mean:+.3g})" for (k, s), v, t in zip(names, verdicts, tests)))
    lines += ["", "## The kernel map's certificate against wm's", "",
              "Every label (K = all), per system: the certified Lipschitz constant (kernel: its RKHS-norm bound "
              "`lip_rkhs`; wm: LipSDP's `lip_sdp`), the validation loss, and Theorem 1's bound (`bound`, the paper's "
              "eq. 23), means over the seeds. The comparison: kernel against the wm gamma whose validation loss is "
              "nearest the kernel's.", "",
              "| system | observer | val_mse | certified constant | bound |", "|---|---|---|---|---|"]
    verdict_lines = []
    for system in systems(ok):
        d = ok[(ok.system == system) & (ok.K == ALL)]
        kern, wm = d[d.method == "kernel"], d[d.method == "wm"]
        if kern.empty or wm.empty or "lip_rkhs" not in d:
            continue
        lines.append(f"| {system} | kernel | {kern.val_mse.mean():.3g} | {kern.lip_rkhs.mean():.3g} | "
                     f"{kern.bound.mean():.3g} |")
        by_gamma = wm.groupby("gamma")[["val_mse", "lip_sdp", "bound"]].mean()
        for g, r in by_gamma.iterrows():
            lines.append(f"| {system} | wm (gamma={g:g}) | {r.val_mse:.3g} | {r.lip_sdp:.3g} | {r.bound:.3g} |")
        near = float((np.log(by_gamma.val_mse) - np.log(kern.val_mse.mean())).abs().idxmin())
        ratio = kern.lip_rkhs.mean() / by_gamma.loc[near, "lip_sdp"]
        verdict_lines.append(f"- {system}: the kernel map's certified constant is {ratio:.3g} times wm's at gamma = "
                             f"{near:g} (validation {by_gamma.loc[near, 'val_mse']:.3g} against the kernel's "
                             f"{kern.val_mse.mean():.3g}): {'looser' if ratio > 1 else 'tighter'}; Theorem 1's bound "
                             f"{kern.bound.mean():.3g} against {by_gamma.loc[near, 'bound']:.3g}.")
    lines += ["", *verdict_lines]
    kp = ok[ok.method == "kpca_kkl"]
    if "trustworthiness" in kp and kp.trustworthiness.notna().any():
        lines += ["", "## Do the coordinates keep the state's neighbourhoods?", "",
                  "kpca_kkl's coordinates scored without labels against the true states (scikit-learn's "
                  "trustworthiness over 500 training instants, 10 neighbours; 1 keeps every neighbourhood), seed 0, "
                  "mean over the budgets (the coordinates' setting is chosen on validation at each K):", ""]
        for system in systems(ok):
            t = kp[kp.system == system].trustworthiness
            if t.notna().any():
                lines.append(f"- {system}: {t.mean():.3f} (min {t.min():.3f})")
    lines += ["", "## Where does the EDMD observer stand?", "",
              "`edmd` identifies its lifted model from every state of the training trajectories, so it runs at K = all "
              "only; both syntheses of its gain (`decay`: the decay-rate LMI at rate 0.1 with the sampled sector "
              "bound; `l2`: the smallest L2 gain). A decay LMI without a solution is a failed run (its status in the "
              "row's metrics.json). Against the cell's best KKL observer at every label (supervised by validation, "
              "and kpca_kkl), paired over the seeds, Holm over the systems:", "",
              "| system | edmd, decay | edmd, l2 | best supervised (K = all) | kpca_kkl (K = all) | l2 vs supervised |",
              "|---|---|---|---|---|---|"]
    everything = scored(df)
    edmd_rows, tests = [], []
    for system in systems(ok):
        d, e_all = ok[(ok.system == system) & (ok.K == ALL)], everything[(everything.system == system)
                                                                          & (everything.method == "edmd")]
        decay = e_all[e_all["method.synthesis"] == "decay"] if "method.synthesis" in e_all else e_all.iloc[:0]
        l2 = d[(d.method == "edmd") & (d["method.synthesis"] == "l2")] if "method.synthesis" in d else d.iloc[:0]
        sup, kp = supervised(d[d.method != "edmd"]), d[d.method == "kpca_kkl"]
        ok_decay = decay[decay.status == "ok"]
        decay_cell = (f"{mean_spread(ok_decay.set_index('seed').score)}" if len(ok_decay) else "-") + \
            (f" ({len(decay) - len(ok_decay)} of {len(decay)} infeasible)" if len(decay) > len(ok_decay) else "")
        test = paired_test(l2.set_index("seed").score, sup[1].set_index("seed").score) if len(l2) and sup else None
        tests.append(test)
        edmd_rows.append((system, decay_cell, mean_spread(l2.set_index("seed").score) if len(l2) else "-",
                          f"{sup[0]}: {mean_spread(sup[1].set_index('seed').score)}" if sup else "-",
                          mean_spread(kp.set_index("seed").score) if len(kp) else "-"))
    valid = [t for t in tests if t is not None]
    verdicts = iter(family_verdicts(valid)[0]) if valid else iter(())
    for row, t in zip(edmd_rows, tests):
        lines.append("| " + " | ".join(row) + f" | {next(verdicts) if t is not None else 'n/a'} |")
    lines += ["", "## Cost", "", "| part | seconds |", "|---|---|"]
    lines += [f"| {k} | {v:.1f} |" for k, v in seconds.items()]
    (out_dir / "REPORT.md").write_text("\n".join(lines) + "\n")


def fig_labels(ok: pd.DataFrame, out_dir: Path) -> list[Path]:
    """Score against K per system: each method's mean and min-max band."""
    ks = budgets(ok)
    names = systems(ok)
    fig, axes = plt.subplots(1, len(names), figsize=(4.2 * len(names), 3.8), squeeze=False)
    x = np.arange(len(ks))
    for ax, system in zip(axes.flat, names):
        d = ok[ok.system == system]
        for method, color in (("mlp", "C2"), ("wm", "C0"), ("kernel", "C1"), ("kpca_kkl", "C3")):
            mean, lo, hi = [], [], []
            for k in ks:
                _, e = chosen(d[d.K == k], method)
                mean.append(e.score.mean() if len(e) else np.nan)
                lo.append(e.score.min() if len(e) else np.nan)
                hi.append(e.score.max() if len(e) else np.nan)
            ax.plot(x, mean, "o-", color=color, label=method)
            ax.fill_between(x, lo, hi, color=color, alpha=0.15, lw=0)
        ax.set(yscale="log", xticks=x, xticklabels=ks, xlabel="labelled samples K", ylabel="score", title=system)
        ax.axhline(1.0, color="k", lw=0.6)
    axes.flat[0].legend(fontsize=7)
    fig.suptitle("Score against the label budget (5 seeds; bands: min-max; 1: the constant predictor)")
    fig.tight_layout()
    return save_figure(fig, out_dir, "fig_labels")


def fig_certificates(ok: pd.DataFrame, out_dir: Path) -> list[Path]:
    """Certified constant against validation loss at every label: kernel and wm per gamma."""
    d = ok[ok.K == ALL]
    names = [s for s in systems(d) if "lip_rkhs" in d]
    if not names:
        return []
    fig, axes = plt.subplots(1, len(names), figsize=(4.2 * len(names), 3.8), squeeze=False)
    for ax, system in zip(axes.flat, names):
        e = d[d.system == system]
        k, w = e[e.method == "kernel"], e[e.method == "wm"]
        ax.scatter(k.val_mse, k.lip_rkhs, color="C1", label="kernel (lip_rkhs)")
        for g, r in w.groupby("gamma"):
            ax.scatter(r.val_mse, r.lip_sdp, s=14, label=f"wm gamma={g:g} (lip_sdp)")
        ax.set(xscale="log", yscale="log", xlabel="validation loss", ylabel="certified constant", title=system)
        ax.legend(fontsize=6)
    fig.suptitle("Certified Lipschitz constants against validation loss (every label; each seed a point)")
    fig.tight_layout()
    return save_figure(fig, out_dir, "fig_certificates")


def add_trustworthiness(ok: pd.DataFrame) -> pd.DataFrame:
    """The ``trustworthiness`` of seed 0's kpca_kkl runs whose folder is here (NaN for the others)."""
    values = []
    for _, r in ok.iterrows():
        value = np.nan
        if r.method == "kpca_kkl" and r.seed == 0 and Path(str(r.run_dir)).is_dir():
            try:
                value = trustworthiness_of(Path(str(r.run_dir)))
            except Exception:  # noqa: BLE001 - a run that cannot be read back is shown without one
                value = np.nan
        values.append(value)
    return ok.assign(trustworthiness=values)


def draw(ok: pd.DataFrame, out_dir: Path) -> None:
    d = scored(ok)
    fig_labels(d, out_dir)
    fig_certificates(d, out_dir)
