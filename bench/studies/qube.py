"""``python -m bench.qube``: the recorded QUBE-Servo 2 study, from scratch.

Runs ``conf/experiment/qube.yaml`` (wm over gamma, trained on recordings 1-7 and on the
identified model), ``qube_nets.yaml`` (mlp, pon) and ``qube_kalman.yaml`` (ekf, ukf through the
model) with the batched launcher, all tested on recordings 8-10, and writes under
``results/qube/``: ``runs.csv`` (the runs.csv schema), ``fig_rmse_per_state.png`` (test RMSE of
each state versus gamma), ``fig_test_recording.png`` (true and estimated alpha and alpha_dot on
test recording 8 for the best wm, the mlp and the EKF), ``timings.csv`` and ``REPORT.md``.

"Best" is chosen without the test recordings: the wm gamma with the lowest mean validation loss
(samples of the training recordings), per training source.
"""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402

from bench.studies.plot import band, example_runs, save_figure  # noqa: E402
from bench.studies.stats import val_test_agreement  # noqa: E402

EXPERIMENTS = ["qube", "qube_nets", "qube_kalman"]
STATES = ("theta", "alpha", "theta_dot", "alpha_dot")
TEST_RECORDING = 8
TARGET = 0.5  # alpha's RMSE against the constant predictor's that the study must beat


def best_wm(ok: pd.DataFrame, train_on: str) -> float | None:
    """The gamma of the wm runs trained on ``train_on`` with the lowest mean val_mse."""
    wm = ok[(ok.method == "wm") & (ok["data.train_on"] == train_on)]
    return None if wm.empty else float(wm.groupby("gamma").val_mse.mean().idxmin())


def summary(ok: pd.DataFrame) -> pd.DataFrame:
    """One row per (method, trained on): mean and spread of each state's test RMSE, and its
    ratio to the constant predictor's; wm at its best gamma by validation."""
    rows = []
    ok = ok.assign(params=ok["method.params"].fillna("") if "method.params" in ok else "")
    for (method, train_on, params), d in ok.groupby(["method", "data.train_on", "params"], dropna=False):
        label = f"{method} ({params} parameters)" if params else method
        if method == "wm":
            gamma = best_wm(ok, train_on)
            d = d[d.gamma == gamma]
            label = f"wm (gamma={gamma:g})"
        if "diverged" in d and d.diverged.fillna(False).astype(bool).any():  # shown, and said
            label += f" ({int(d.diverged.fillna(False).astype(bool).sum())}/{len(d)} diverged)"
        row = {"method": label, "trained on": train_on if method not in ("ekf", "ukf") else "model (filter)",
               "runs": len(d)}
        for s in STATES:
            row[s] = d[f"rmse_{s}"].mean()
            row[f"{s}_sd"] = d[f"rmse_{s}"].std(ddof=0)
            row[f"{s}_ratio"] = (d[f"rmse_{s}"] / d[f"trivial_rmse_{s}"]).mean()
        rows.append(row)
    return pd.DataFrame(rows)


def region_line(ok: pd.DataFrame) -> str:
    """How far the model's training trajectories of the study's seeds go outside the box the
    training recordings cover (as a share of each state's recorded range)."""
    from bench.data.datasets import DataConfig, model_trajectories, recording_runs
    from systems.qube import Qube

    system = Qube()
    cfg = DataConfig(train_on="model").for_system(system)
    rec = np.concatenate([r.x for r in recording_runs(system, cfg.train_files, 0)])
    lo, hi = rec.min(axis=0), rec.max(axis=0)
    worst = -np.inf
    for seed in sorted(ok.seed.unique()):
        x = model_trajectories(system, cfg, int(seed))
        worst = max(worst, float(np.max(np.maximum(lo - x.min((0, 1)), x.max((0, 1)) - hi) / (hi - lo))))
    if worst > 0:
        return (f"over the {ok.seed.nunique()} seeds the largest excursion beyond the recorded range is {worst:.1%} "
                "of that state's range, within the margin")
    return f"over the {ok.seed.nunique()} seeds every trajectory stays inside the recorded range"


def fig_rmse(ok: pd.DataFrame, out_dir: Path) -> list[Path]:
    fig, axes = plt.subplots(1, 4, figsize=(15, 3.6))
    wm = ok[ok.method == "wm"]
    for ax, s in zip(axes, STATES):
        for train_on, style in (("recordings", "-"), ("model", "--")):
            band(ax, wm[wm["data.train_on"] == train_on], "gamma", f"rmse_{s}", ls=style,
                  label=f"wm, trained on {train_on}")
        for method, color in (("mlp", "C2"), ("pon", "C3"), ("ekf", "C4"), ("ukf", "C5")):
            d = ok[(ok.method == method) & (ok["data.train_on"] == "recordings")]
            if method in ("ekf", "ukf") and "method.params" in d:
                d = d[d["method.params"] == "published"]
            if len(d):
                ax.axhline(d[f"rmse_{s}"].mean(), color=color, ls=":", label=f"{method} (recordings)"
                           if method in ("mlp", "pon") else method)
        ax.axhline(ok[f"trivial_rmse_{s}"].iloc[0], color="k", lw=0.8, label="constant predictor")
        ax.set(xscale="log", yscale="log", xlabel="prior bound gamma", title=f"test RMSE of {s}")
    axes[0].legend(fontsize=7)
    fig.suptitle("QUBE-Servo 2, test recordings 8-10 (5 seeds: mean, min-max band)")
    return save_figure(fig, out_dir, "fig_rmse_per_state")


def fig_recording(ok: pd.DataFrame, out_dir: Path) -> list[Path]:
    """True and estimated alpha and alpha_dot on a test recording (seed 0's runs)."""
    from bench.pipeline.estimate import load_run
    from systems.qube import Qube

    system = Qube()
    t, x = system.load_recording(TEST_RECORDING)
    picks = example_runs(ok, best_wm(ok, "recordings"))
    fig, axes = plt.subplots(2, 1, figsize=(11, 6), sharex=True)
    for ax, i in zip(axes, (1, 3)):
        ax.plot(t, x[:, i], "k", lw=1.2, label="recorded")
    for label, run_dir in picks:
        spec, observer = load_run(run_dir)
        x_hat = observer.estimate(t, system.h(x)[None])[0]
        for ax, i in zip(axes, (1, 3)):
            ax.plot(t, x_hat[:, i], lw=0.9, label=label)
    axes[0].set(ylabel="alpha [rad] (0 hanging)",
                title=f"test recording {TEST_RECORDING}: estimates from the arm angle theta alone")
    axes[1].set(ylabel="alpha_dot [rad/s]", xlabel="time [s]")
    axes[0].legend(fontsize=8, ncol=4)
    for ax in axes:
        ax.axvspan(0, 1.0, color="0.9", lw=0)  # the burn-in, not scored
    return save_figure(fig, out_dir, "fig_test_recording")


def write_report(out_dir: Path, df: pd.DataFrame, seconds: dict[str, float]) -> None:
    ok = df[df.status == "ok"]
    table = summary(ok)
    lines = ["# QUBE-Servo 2: observers on the recorded pendulum", "",
             "Written by `python -m bench.qube` from `runs.csv`. Output y = theta (the arm encoder), "
             "training recordings 1-7, test recordings 8-10, scored after a 1 s burn-in; angles as "
             "wrapped differences; alpha is measured from the hanging position. Mean over seeds "
             "(the spread is the standard deviation); ratio = RMSE / the constant predictor's "
             "(the training recordings' mean state, for every row, whatever it was trained on). wm is shown at "
             "its gamma of lowest mean validation loss (validation samples are held-out time blocks of the "
             "training recordings, never the test recordings). The "
             "networks learn the states standardized by the training samples' mean and spread "
             "(`method.scale_states`, this system's default), so wm's gamma bounds the map onto the "
             "standardized states; saved in physical units, its certified constant is at most gamma "
             "times the largest spread.", "",
             "| method | trained on | runs | " + " | ".join(f"RMSE {s} (ratio)" for s in STATES) + " |",
             "|---|---|---|" + "---|" * len(STATES)]
    for _, r in table.iterrows():
        cells = [f"{r[s]:.3g} ± {r[s + '_sd']:.2g} ({r[s + '_ratio']:.2f})" for s in STATES]
        lines.append(f"| {r['method']} | {r['trained on']} | {r['runs']} | " + " | ".join(cells) + " |")
    triv = {s: ok[f"trivial_rmse_{s}"].iloc[0] for s in STATES}
    lines += ["", "Constant predictor: " + ", ".join(f"{s} {v:.3g}" for s, v in triv.items()) + ".", "",
              "## Best method per state (lowest mean RMSE in the table)", ""]
    for s in STATES:
        r = table.loc[table[s].idxmin()]
        lines.append(f"- {s}: {r['method']} trained on {r['trained on']}, RMSE {r[s]:.3g} "
                     f"({r[s + '_ratio']:.2f} of the constant predictor's)")
    lines += ["", "## The target: alpha below 0.5 x the constant predictor's, best wm and mlp trained on the "
              "recordings", ""]
    for label in dict.fromkeys(t for t in table.method if t.startswith("wm") or t == "mlp"):
        r = table[(table.method == label) & (table["trained on"] == "recordings")]
        if len(r):
            ratio = float(r.alpha_ratio.iloc[0])
            lines.append(f"- {label}: alpha ratio {ratio:.2f}: {'reached' if ratio < TARGET else 'not reached'}")
    wm = ok[(ok.method == "wm") & (ok["data.train_on"] == "recordings")]
    by_gamma = (wm.rmse_alpha / wm.trivial_rmse_alpha).groupby(wm.gamma).mean()
    lines += ["", "alpha ratio of wm per gamma, trained on the recordings: "
              + ", ".join(f"{g:g}: {v:.2f}" for g, v in by_gamma.items()) + ".", "",
              "## Sim-to-real", "",
              "wm trained on the identified model against wm trained on the recordings, both scored on the test "
              "recordings against the same constant predictor (the training recordings' mean state). The model's "
              "training trajectories start from recorded states at instants drawn from the training recordings and "
              "are kept only inside the box the training recordings cover, widened by 5 % of each state's range "
              f"({region_line(ok)}). Mean RMSE and ratio per gamma:", ""]
    wm_model = ok[(ok.method == "wm") & (ok["data.train_on"] == "model")]
    lines += ["| gamma | alpha RMSE (ratio), recordings | alpha RMSE (ratio), model | alpha_dot ratio, recordings | "
              "alpha_dot ratio, model |", "|---|---|---|---|---|"]
    for g in by_gamma.index:
        r, m = wm[wm.gamma == g], wm_model[wm_model.gamma == g]
        lines.append(f"| {g:g} | {r.rmse_alpha.mean():.3g} ({by_gamma[g]:.2f}) | {m.rmse_alpha.mean():.3g} "
                     f"({(m.rmse_alpha / m.trivial_rmse_alpha).mean():.2f}) | "
                     f"{(r.rmse_alpha_dot / r.trivial_rmse_alpha_dot).mean():.2f} | "
                     f"{(m.rmse_alpha_dot / m.trivial_rmse_alpha_dot).mean():.2f} |")
    better = [g for g in by_gamma.index if len(wm_model[wm_model.gamma == g])
              and wm_model[wm_model.gamma == g].rmse_alpha.mean() < wm[wm.gamma == g].rmse_alpha.mean()]
    lines += ["", (f"Training on the model gives the lower alpha RMSE at {', '.join(f'gamma = {g:g}' for g in better)}; "
                   "the recordings' own data at the other gammas." if better else
                   f"Training on the recordings gives the lower alpha RMSE at every one of the {len(by_gamma)} gammas."),
              "",
              "## Does validation predict test?", "",
              "Validation samples are held-out time blocks of the training recordings (`data.val_split=blocks`: "
              "the middle block of every five). Spearman's rank correlation across gamma between wm's mean "
              "validation loss and mean test loss: "
              + ", ".join(f"trained on the {src} {val_test_agreement(ok[(ok.method == 'wm') & (ok['data.train_on'] == src)])[0]:.2f}"
                         for src in ("recordings", "model"))
              + ".", "",
              "## What the baselines are told", "",
              "The EKF and UKF know the identified model's equations; their q and R's floor (the encoders' "
              "quantization) were chosen on the training recordings' validation loss, and there is no added noise, "
              "so nothing about the test recordings is told to them through q and R: the suite's honest variant "
              "(`method.noise_from=train`) is the same filter here. The model's published parameters are the ones "
              "the recordings' authors give \"after identification on hardware data\" (learn_observe_KKL, "
              "`learn_KKL/system.py`), without saying on which recordings: whether the test recordings were among "
              "them is not known. So each filter runs twice: with the published parameters, and with parameters "
              "identified on the training recordings 1-7 alone (`method.params=identified`, `methods/param_fit.py`: "
              "short-window simulation error). The learned observers know neither the model nor anything of the "
              "test recordings."]
    lines += ["", "## Cost", "", "Each sweep's seconds (its command line, networks trained in stacks "
              "then the jobs), and the study's total.", "", "| part | seconds |", "|---|---|"]
    lines += [f"| {k} | {v:.1f} |" for k, v in seconds.items()]
    (out_dir / "REPORT.md").write_text("\n".join(lines) + "\n")


def draw(ok: pd.DataFrame, out_dir: Path) -> None:
    fig_rmse(ok, out_dir)
    fig_recording(ok, out_dir)
