"""``python -m bench.baselines``: learned observers against filters on a learned or a wrong model.

Runs ``conf/experiment/baselines_*.yaml`` with the batched launcher: on the paper's Lorenz
system, Van der Pol and the reversed Duffing oscillator driven by multisines (each at zero and at
a moderate measurement noise, sigma = 0.1 in training and test), the Qube and the double pendulum
recordings, 5 seeds: the learned observers (the mlp; wm at gamma 3, 30, 300; on the input
systems the mlp with ``kkl.input_mode=filter``), the EKF and UKF with the true model (on the
recordings: with the published and with the identified parameters, ``method.params``) and with
a wrong model (``method.model_error`` in 0.02 .. 0.5; on the recordings around the identified
parameters), and the EKF and UKF on a model identified by
SINDy (``sindy_ekf``, ``sindy_ukf``). Writes under ``results/baselines/``: ``runs.csv``,
``REPORT.md``, ``fig_model_error.png`` (score against the model's error, the learned observer as
a band) and ``fig_sindy_coefficients.png`` (identified against true coefficients), ``timings.csv``.

The yardstick is the leaderboard's score: per run, the mean over the unmeasured states of test
RMSE over the constant predictor's (:data:`SCORED`). Choices made on validation only: the learned
observer of a cell is the design (mlp, wm at its gamma, mlp-filter) of lowest mean validation loss
over the seeds (they share validation samples); a SINDy filter's q, and which of sindy_ekf and
sindy_ukf, by mean validation loss (the filters share validation trajectories). A comparison is
the paired t-test over seeds, Holm-corrected over its family (``bench.studies.stats``).
"""

from __future__ import annotations

import json
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402

from bench.studies.plot import save_figure  # noqa: E402
from bench.studies.selection import mean_spread  # noqa: E402
from bench.studies.stats import family_verdicts, paired_test  # noqa: E402

GROUPS = ("lorenz", "inputs", "qube", "pendulum")
EXPERIMENTS = [f"baselines_{g}{part}" for g in GROUPS for part in ("", "_wm", "_filters", "_sindy")
               + (("_published",) if g in ("qube", "pendulum") else ())]
SCORED = {"lorenz": ("x1", "x3"), "vanderpol": ("x2",), "duffing": ("x2",), "qube": ("alpha", "theta_dot", "alpha_dot"),
          "double_pendulum": ("phi2", "dphi1", "dphi2")}
ERRORS = (0.0, 0.02, 0.05, 0.1, 0.2, 0.5)
LEARNED = ("mlp", "wm", "mlp-filter")


def scored(ok: pd.DataFrame) -> pd.DataFrame:
    """The rows with their ``score`` and ``design`` (mlp, wm, mlp-filter, ekf, ukf, sindy_ekf,
    sindy_ukf) and ``params`` (the filters' parameters: true, published or identified)."""
    ok = ok.copy()
    ok["score"] = [np.mean([r[f"rmse_{s}"] / r[f"trivial_rmse_{s}"] for s in SCORED[r.system]])
                   for _, r in ok.iterrows()]
    mode = ok["kkl.input_mode"].fillna("ignore") if "kkl.input_mode" in ok else "ignore"
    ok["design"] = np.where((ok.method == "mlp") & (mode == "filter"), "mlp-filter", ok.method)
    params = ok["method.params"].fillna("published") if "method.params" in ok else "published"
    recorded = ok.system.isin(["qube", "double_pendulum"])
    ok["params"] = np.where(ok.method.isin(["ekf", "ukf"]), np.where(recorded, params, "true"), "")
    ok["error"] = ok["method.model_error"].fillna(0.0) if "method.model_error" in ok else 0.0
    return ok


def cells(ok: pd.DataFrame) -> list[tuple[str, float]]:
    """The (system, noise) cells, in the study's order."""
    order = {s: i for i, s in enumerate(SCORED)}
    return sorted({(s, float(n)) for s, n in zip(ok.system, ok.noise)}, key=lambda c: (order.get(c[0], 99), c[1]))


def learned_choice(d: pd.DataFrame) -> tuple[str, pd.Series] | None:
    """The cell's learned observer chosen by mean validation loss (wm at its best gamma): its
    label and its score per seed; None where the cell has no learned observer's row with a
    validation loss (a partial table)."""
    best: tuple[float, str, pd.Series] | None = None
    for design in LEARNED:
        e = d[d.design == design]
        if design == "wm" and not e.empty:
            means = e.groupby("gamma").val_mse.mean().dropna()
            if means.empty:
                continue
            gamma = float(means.idxmin())
            e, label = e[e.gamma == gamma], f"wm (gamma={gamma:g})"
        else:
            label = design
        val = float(e.val_mse.mean()) if not e.empty else float("nan")
        if np.isfinite(val) and (best is None or val < best[0]):
            best = (val, label, e.set_index("seed").score)
    return None if best is None else (best[1], best[2])


def sindy_choice(d: pd.DataFrame) -> tuple[str, pd.Series, pd.DataFrame] | None:
    """The cell's SINDy filter chosen by mean validation loss over (method, q): its label, its
    score per seed and its rows."""
    s = d[d.design.isin(["sindy_ekf", "sindy_ukf"])]
    if s.empty:
        return None
    means = s.groupby(["design", "method.q"]).val_mse.mean()
    if means.dropna().empty:
        return None
    design, q = means.idxmin()
    e = s[(s.design == design) & (s["method.q"] == q)]
    return f"{design} (q={q:g})", e.set_index("seed").score, e

def filter_scores(d: pd.DataFrame, design: str, params: str) -> dict[float, pd.Series]:
    """A filter's score per seed at each model error."""
    e = d[(d.design == design) & (d.params == params)]
    return {float(err): g.set_index("seed").score for err, g in e.groupby("error")}


def crossover(learned: pd.Series, by_error: dict[float, pd.Series]) -> tuple[str, list[str]]:
    """Where the learned observer overtakes a filter with a wrong model: the first error at
    which the filter's mean score is above the learned observer's, and the interval between the
    largest error at which the filter is still significantly lower and the smallest at which it
    is significantly higher (Holm over the error grid); with each error's verdict."""
    errors = sorted(by_error)
    tests = [paired_test(by_error[e], learned) for e in errors]
    verdicts, _ = family_verdicts(tests)
    first = next((e for e, t in zip(errors, tests) if t.mean > 0), None)
    lower = [e for e, v in zip(errors, verdicts) if v == "lower"]
    higher = [e for e, v in zip(errors, verdicts) if v == "higher"]
    lo = max((e for e in lower if not higher or e < min(higher)), default=None)
    hi = min((e for e in higher if lo is None or e > lo), default=None)
    where = "never, on the grid" if first is None else f"at {first:g}"
    interval = f"[{'0' if lo is None else f'{lo:g}'}, {'> 0.5' if hi is None else f'{hi:g}'}]"
    return f"{where} (interval {interval})", [f"{e:g}: {v}" for e, v in zip(errors, verdicts)]


def sindy_runs(ok: pd.DataFrame) -> dict[tuple[str, float], dict]:
    """Seed 0's chosen SINDy model per cell: its sindy.json, and its coefficients from sindy.npz."""
    out = {}
    for system, noise in cells(ok):
        d = ok[(ok.system == system) & (ok.noise == noise)]
        pick = sindy_choice(d)
        if pick is None:
            continue
        chosen = pick[2]
        run_dir = Path(chosen[chosen.seed == chosen.seed.min()].run_dir.iloc[0])
        if (run_dir / "sindy.json").exists() and (run_dir / "sindy.npz").exists():
            with np.load(run_dir / "sindy.npz", allow_pickle=False) as f:
                coefficients = np.asarray(f["coefficients"], dtype=float)
            out[(system, noise)] = {**json.loads((run_dir / "sindy.json").read_text()), "coefficients": coefficients}
    return out


def write_report(out_dir: Path, df: pd.DataFrame, seconds: dict[str, float]) -> None:
    ok = scored(df[df.status == "ok"])
    lines = ["# Learn an observer, or learn a model and filter with it?", "",
             "Written by `python -m bench.baselines` from `runs.csv`. Score: per run, the mean over the "
             "unmeasured states of test RMSE over the constant predictor's (the leaderboard's yardstick; "
             "lower is better), mean ± spread over 5 seeds. Simulated systems: the inputs study's protocol "
             "(Van der Pol and Duffing driven by multisines, tested on multisines), noise = test noise. "
             "Recordings: their studies' protocols. Every choice is made on validation: the learned observer "
             "of a cell is the design of lowest mean validation loss among the mlp, wm at gamma 3, 30, 300 and "
             "(inputs) the mlp with the input filtered; the SINDy filter is sindy_ekf or sindy_ukf at the q "
             "of lowest mean validation loss. Tests: paired t-tests over the seeds, Holm-corrected within each "
             "question's family.", "",
             "## What each filter is told", "",
             "- **true model**: the simulator's equations and parameters (simulated systems).",
             "- **published / identified** (recordings): the model's equations with the parameters its "
             "authors published, or with the parameters identified on the training recordings alone "
             "(`method.params=identified`: short-window simulation error, `methods/param_fit.py`). The double "
             "pendulum's published parameters were estimated on pieces 1-26, which hold its test pieces 21-26; "
             "the Qube's source does not say which recordings it used.",
             "- **wrong model**: each uncertain parameter scaled by (1 + eps s_i), seeded signs "
             "(`method.model_error`).",
             "- **SINDy**: a model identified by PySINDy from the training trajectories only (derivatives by "
             "finite differences, a polynomial library, with sines and cosines of the angles on the "
             "recordings; degree and threshold by one-step validation error). Every filter is told the "
             "training noise only (`method.noise_from=train`).", "",
             "## Does a learned model plus a filter beat a learned observer?", "",
             "| system | noise | learned observer (by validation) | score | SINDy filter (by validation) | score "
             "| filter with the true model (EKF) | SINDy filter vs learned |", "|---|---|---|---|---|---|---|---|"]
    tests, rows = [], []
    for system, noise in cells(ok):
        d = ok[(ok.system == system) & (ok.noise == noise)]
        choice = learned_choice(d)
        if choice is None:  # a partial table: the cell has no learned observer to set beside
            continue
        label, learned = choice
        pick = sindy_choice(d)
        reference = "true" if system not in ("qube", "double_pendulum") else "identified"
        ekf = filter_scores(d, "ekf", reference).get(0.0)
        rows.append((system, noise, label, learned, pick, ekf, reference))
        tests.append(paired_test(pick[1], learned) if pick is not None else None)
    valid = [t for t in tests if t is not None]
    verdicts = iter(family_verdicts(valid)[0]) if valid else iter(())
    for (system, noise, label, learned, pick, ekf, reference), t in zip(rows, tests):
        verdict = next(verdicts) if t is not None else "n/a"
        lines.append(f"| {system} | {noise:g} | {label} | {mean_spread(learned)} | "
                     f"{pick[0] if pick else 'failed'} | {mean_spread(pick[1]) if pick else '-'} | "
                     f"{mean_spread(ekf) + ('' if reference == 'true' else ' (identified)') if ekf is not None else '-'} | "
                     f"{verdict} |")
    n_lower = sum(v == "lower" for v in family_verdicts(valid)[0]) if valid else 0
    n_higher = sum(v == "higher" for v in family_verdicts(valid)[0]) if valid else 0
    lines += ["", f"The SINDy filter is significantly lower than the learned observer in {n_lower} of {len(valid)} "
              f"cells and higher in {n_higher} (Holm over the {len(valid)} cells).", "",
              "## When does the learned observer overtake a filter with a wrong model?", "",
              "Per cell and filter: the smallest model error on the grid at which the filter's mean score is above "
              "the learned observer's, and the interval between the largest error at which the filter is still "
              "significantly lower and the smallest at which it is significantly higher (Holm over the six "
              "errors; each error's verdict after it).", ""]
    for system, noise, label, learned, _, _, reference in rows:
        d = ok[(ok.system == system) & (ok.noise == noise)]
        for design in ("ekf", "ukf"):
            by_error = filter_scores(d, design, reference)
            if not by_error:
                continue
            where, verdicts_e = crossover(learned, by_error)
            lines.append(f"- {system}, noise {noise:g}, {design} ({reference} parameters) against {label}: "
                         f"crossover {where}; " + ", ".join(verdicts_e))
    lines += ["", "## On the recordings: how much of the filters' advantage survives identified parameters?", "",
              "| system | filter | published | identified | learned observer | identified vs published | "
              "identified vs learned |", "|---|---|---|---|---|---|---|"]
    rec_tests, rec_rows = [], []
    for system, noise, label, learned, _, _, _ in rows:
        if system not in ("qube", "double_pendulum"):
            continue
        d = ok[(ok.system == system) & (ok.noise == noise)]
        for design in ("ekf", "ukf"):
            pub, ide = filter_scores(d, design, "published").get(0.0), filter_scores(d, design, "identified").get(0.0)
            if pub is None or ide is None:
                continue
            rec_rows.append((system, design, pub, ide, label, learned))
            rec_tests += [paired_test(ide, pub), paired_test(ide, learned)]
    rec_verdicts = iter(family_verdicts(rec_tests)[0]) if rec_tests else iter(())
    for system, design, pub, ide, label, learned in rec_rows:
        lines.append(f"| {system} | {design} | {mean_spread(pub)} | {mean_spread(ide)} | {label}: {mean_spread(learned)} | "
                     f"{next(rec_verdicts)} | {next(rec_verdicts)} |")
    lines += ["", "## The identified models", "",
              "Seed 0's chosen SINDy model per cell: library degree, threshold, number of terms and its one-step "
              "prediction error at the validation instants (relative to the one-step change: a model that predicts "
              "no change scores about 1).", "",
              "| system | noise | degree | threshold | terms | one-step validation error |", "|---|---|---|---|---|---|"]
    models = sindy_runs(ok)
    for (system, noise), m in models.items():
        lines.append(f"| {system} | {noise:g} | {m['degree']} | {m['threshold']:g} | {m['terms']} | "
                     f"{m['validation_one_step_error']:.3g} |")
    for (system, noise), m in models.items():
        if noise == 0 and system in ("lorenz", "vanderpol", "duffing"):
            lines += ["", f"{system}, noise 0:", "", *[f"    {eq}" for eq in m["equations"]]]
    lines += ["", "## Cost", "", "| part | seconds |", "|---|---|"]
    lines += [f"| {k} | {v:.1f} |" for k, v in seconds.items()]
    (out_dir / "REPORT.md").write_text("\n".join(lines) + "\n")


def fig_model_error(ok: pd.DataFrame, out_dir: Path) -> list[Path]:
    """Score against the model error per cell: the EKF and UKF (mean, min-max band), the learned
    observer and the SINDy filter as horizontal bands."""
    grid = cells(ok)
    fig, axes = plt.subplots(2, (len(grid) + 1) // 2, figsize=(4 * ((len(grid) + 1) // 2), 7), squeeze=False)
    for ax, (system, noise) in zip(axes.flat, grid):
        d = ok[(ok.system == system) & (ok.noise == noise)]
        reference = "true" if system not in ("qube", "double_pendulum") else "identified"
        x = np.array([max(e, 0.005) for e in ERRORS])  # eps = 0 drawn at the axis' left end
        for design, color in (("ekf", "C4"), ("ukf", "C5")):
            by = filter_scores(d, design, reference)
            if by:
                errs = sorted(by)
                mean = [by[e].mean() for e in errs]
                ax.plot([max(e, 0.005) for e in errs], mean, "o-", color=color, label=f"{design} ({reference})")
                ax.fill_between([max(e, 0.005) for e in errs], [by[e].min() for e in errs],
                                [by[e].max() for e in errs], color=color, alpha=0.15, lw=0)
        choice = learned_choice(d)
        if choice is not None:
            label, learned = choice
            ax.axhspan(learned.min(), learned.max(), color="C2", alpha=0.25, lw=0)
            ax.axhline(learned.mean(), color="C2", label=label)
        pick = sindy_choice(d)
        if pick is not None:
            ax.axhline(pick[1].mean(), color="C1", ls="--", label=pick[0])
        ax.set(xscale="log", yscale="log", xticks=x, xticklabels=[f"{e:g}" for e in ERRORS],
               xlabel="model error eps", ylabel="score", title=f"{system}, noise {noise:g}")
        ax.legend(fontsize=6)
    for ax in list(axes.flat)[len(grid):]:
        ax.axis("off")
    fig.suptitle("Filters with a wrong model against the learned observer (5 seeds; bands: min-max)")
    fig.tight_layout()
    return save_figure(fig, out_dir, "fig_model_error")


def fig_sindy_coefficients(ok: pd.DataFrame, out_dir: Path) -> list[Path]:
    """Identified against true coefficients of the simulated systems' chosen SINDy models
    (seed 0, each noise level): every library term of every equation one point."""
    from bench.config.registry import get_system
    from methods.sindy import fit_sindy

    models = {k: m for k, m in sindy_runs(ok).items() if k[0] in ("lorenz", "vanderpol", "duffing")}
    if not models:
        return []
    fig, axes = plt.subplots(1, len({s for s, _ in models}), figsize=(4.5 * len({s for s, _ in models}), 4),
                             squeeze=False)
    for ax, system in zip(axes.flat, dict.fromkeys(s for s, _ in models)):
        sys_ = get_system(system)
        rng = np.random.default_rng(0)
        x = rng.uniform(-2, 2, size=(400, sys_.n))
        u = rng.uniform(-1, 1, size=(400, sys_.n_u)) if sys_.n_u else None
        for (s, noise), m in models.items():
            if s != system:
                continue
            exact = fit_sindy([x], 1.0, int(m["degree"]), 1e-6, None if u is None else [u], x_dot=[sys_.f(x, u)])
            found = m["coefficients"]
            if found.shape != exact.coefficients.shape:
                continue
            ax.scatter(exact.coefficients.ravel(), found.ravel(), s=14, label=f"noise {noise:g}")
        lim = ax.get_xlim()
        ax.plot(lim, lim, "k", lw=0.6)
        ax.set(xlabel="true coefficient", ylabel="identified coefficient", title=system)
        ax.legend(fontsize=7)
    fig.suptitle("SINDy's identified coefficients against the true ones (seed 0; every library term)")
    fig.tight_layout()
    return save_figure(fig, out_dir, "fig_sindy_coefficients")


def draw(ok: pd.DataFrame, out_dir: Path) -> None:
    d = scored(ok)
    fig_model_error(d, out_dir)
    fig_sindy_coefficients(d, out_dir)
