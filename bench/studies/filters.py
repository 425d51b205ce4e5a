"""``python -m bench.filters``: estimators that learn their own filter, against the fixed filter.

Runs ``conf/experiment/filters_*.yaml`` with the batched launcher: on the paper's Lorenz system at
four measurement noise levels (sigma = 0, 0.1, 1, 10, in training and test), Van der Pol and the
reversed Duffing oscillator driven by multisines (the baselines study's protocol; the KKL
observers filter the input too, ``kkl.input_mode=filter``), the Qube and the double pendulum
recordings (their studies' protocols), 5 seeds: the KKL observers on the task's fixed filter
(the mlp; wm at gamma 3, 30, 300), ``kkl_learned`` (its filter learned at ``method.lr_filter``
1e-2, and at 0: the task's filter kept, the map trained on windows; and with the Wang-Manchester
map at gamma = 30), the sequence models ``gru`` and ``ssm``, and the EKF, UKF and particle filter
with the true model (on the recordings: parameters identified on the training recordings), told
the training noise; the particle filter (1000 particles) over its validation grid of q and R's floor. Writes under ``results/filters/``: ``runs.csv``, ``REPORT.md``,
``fig_filters.png`` (score per design and task), ``fig_poles.png`` (the learned poles against the
task's) and ``timings.csv``.

The yardstick is the leaderboard's score (the mean over the unmeasured states of test RMSE over
the constant predictor's). Choices on validation only: wm's gamma and the particle filter's (q,
R's floor) per task by mean validation loss; "the best KKL observer" of a task the one of mlp, wm, kkl_learned (either rate) and its wm
variant of lowest mean validation loss, likewise the best sequence model (gru, ssm) and the best
linearizing filter (ekf, ukf). Comparisons: paired t-tests over seeds, Holm over each question's
family (the tasks). A diverged run (its estimate left the data's range, as every observer's row
says) scores as it is and is counted.
"""

from __future__ import annotations

import json
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402

from bench.studies.baselines import SCORED  # noqa: E402
from bench.studies.plot import save_figure  # noqa: E402
from bench.studies.selection import by_validation, mean_spread  # noqa: E402
from bench.studies.stats import family_verdicts, paired_test  # noqa: E402

GROUPS = ("lorenz", "inputs", "qube", "pendulum")
PARTS = ("", "_wm", "_kkl", "_kklwm", "_seq", "_filters", "_pf")
EXPERIMENTS = [f"filters_{g}{part}" for g in GROUPS for part in PARTS]
KKL = ("mlp", "wm", "kkl_learned", "kkl_learned (lr_filter=0)", "kkl_learned-wm")
SEQUENCE = ("gru", "ssm")
LINEARIZING = ("ekf", "ukf")
DESIGNS = (*KKL, *SEQUENCE, *LINEARIZING, "pf")


def scored(rows: pd.DataFrame) -> pd.DataFrame:
    """The ok rows (diverged ones among them: the row's ``diverged``) with their ``score``,
    ``design`` and ``task`` (system, and for Lorenz its noise level)."""
    d = rows[rows.status == "ok"].copy()
    d["diverged"] = d["diverged"].fillna(False).astype(bool) if "diverged" in d else False
    d["score"] = [np.mean([r[f"rmse_{s}"] / r[f"trivial_rmse_{s}"] for s in SCORED[r.system]]) for _, r in d.iterrows()]
    lr = d["method.lr_filter"] if "method.lr_filter" in d else pd.Series(np.nan, index=d.index)
    kind = d["method.map"] if "method.map" in d else pd.Series("", index=d.index)
    design = d.method.astype(str).copy()
    learned = d.method == "kkl_learned"
    design[learned & (kind == "wm")] = "kkl_learned-wm"
    design[learned & (kind != "wm") & (lr == 0)] = "kkl_learned (lr_filter=0)"
    d["design"] = design
    d["task"] = [f"{r.system} (sigma={r.noise:g})" if r.system == "lorenz" else r.system for _, r in d.iterrows()]
    return d


def tasks(d: pd.DataFrame) -> list[str]:
    return list(dict.fromkeys(d.sort_values(["system", "noise"], key=lambda c: c.map(_order) if c.name == "system"
                                            else c).task))


def _order(system: str) -> int:
    return list(SCORED).index(system) if system in SCORED else len(SCORED)


def chosen(d: pd.DataFrame, design: str) -> tuple[str, pd.DataFrame]:
    """A design's rows in a task, wm at its gamma and the particle filter at its (q, R's floor)
    of lowest mean validation loss."""
    e = d[d.design == design]
    if design == "wm" and len(e):
        gamma = float(e.groupby("gamma").val_mse.mean().idxmin())
        return f"wm (gamma={gamma:g})", e[e.gamma == gamma]
    if design == "pf" and len(e):
        q, floor = e.groupby(["method.q", "method.r_floor"]).val_mse.mean().idxmin()
        return f"pf (q={q:g}, r_floor={floor:g})", e[(e["method.q"] == q) & (e["method.r_floor"] == floor)]
    return design, e


def best_of(d: pd.DataFrame, designs: tuple[str, ...]) -> tuple[str, pd.DataFrame] | None:
    """Of ``designs``, the one of lowest mean validation loss in the task."""
    return by_validation(d, designs, chosen)


def _by_seed(e: pd.DataFrame) -> pd.Series:
    return e.set_index("seed").score


def learned_poles(d: pd.DataFrame) -> pd.DataFrame:
    """Per kkl_learned run whose folder is here: its task, design, and each pole's initial and
    learned real part (``filter.json``), one row per pole."""
    out = []
    for _, r in d[d.method == "kkl_learned"].iterrows():
        path = Path(str(r.run_dir)) / "filter.json"
        if not path.is_file():
            continue
        info = json.loads(path.read_text())
        for i, (a, b) in enumerate(zip(info["initial"]["poles"], info["learned"]["poles"])):
            out.append({"task": r.task, "design": r.design, "seed": r.seed, "pole": i, "initial": a[0],
                        "learned": b[0], "learned_imag": b[1], "h2_initial": info["initial"]["h2_norm"],
                        "h2_learned": info["learned"]["h2_norm"]})
    return pd.DataFrame(out)


def _question(lines: list[str], title: str, intro: str, pairs: list[tuple[str, str, pd.Series, str, pd.Series]]) -> None:
    """A question's section: per task ``(task, label a, scores a, label b, scores b)``, a paired
    test of a against b, Holm over the tasks."""
    lines += ["", f"## {title}", "", intro, "", "| task | a | score a | b | score b | mean a - b | verdict (Holm) |",
              "|---|---|---|---|---|---|---|"]
    tests = [paired_test(a, b) for _, _, a, _, b in pairs]
    verdicts = family_verdicts(tests)[0] if tests else []
    for (task, la, a, lb, b), t, v in zip(pairs, tests, verdicts):
        lines.append(f"| {task} | {la} | {mean_spread(a)} | {lb} | {mean_spread(b)} | {t.mean:+.3g} | {v} |")
    if tests:
        lines += ["", f"a lower in {sum(v == 'lower' for v in verdicts)}, no difference in "
                  f"{sum(v == 'no difference' for v in verdicts)}, higher in {sum(v == 'higher' for v in verdicts)} "
                  f"of {len(tests)} tasks (Holm-corrected)."]


def write_report(out_dir: Path, df: pd.DataFrame, seconds: dict[str, float]) -> None:
    d = scored(df)
    names = tasks(d)
    lines = ["# Estimators that learn their own filter", "",
             "Written by `python -m bench.filters` from `runs.csv`. Score: the mean over the unmeasured states of test "
             "RMSE over the constant predictor's (lower is better), mean ± spread over 5 seeds; `n div`: runs whose "
             "estimate diverged (scored as they are). wm's gamma per task by validation. `kkl_learned (lr_filter=0)` "
             "keeps the task's filter and trains its map on windows as `kkl_learned` does; `kkl_learned-wm` has the "
             "Wang-Manchester map at gamma = 30; the particle filter at its (q, R's floor) by validation.", "",
             "## Score per task", "", "| task | " + " | ".join(DESIGNS) + " |", "|---|" + "---|" * len(DESIGNS)]
    for task in names:
        t = d[d.task == task]
        cells = []
        for design in DESIGNS:
            label, e = chosen(t, design)
            div = int(e.diverged.sum())
            cells.append((mean_spread(_by_seed(e)) + (f" ({div} div)" if div else "")) if len(e) else "-")
        lines.append(f"| {task} | " + " | ".join(cells) + " |")
    failed = df[df.status != "ok"]
    if len(failed):
        lines += ["", f"Failed runs (no score): {len(failed)}: "
                  + ", ".join(f"{k} {v}" for k, v in failed.groupby(["system", "method"]).size().items()) + "."]
    learn, seq, pf = [], [], []
    for task in names:
        t = d[d.task == task]
        fixed, free = t[t.design == "kkl_learned (lr_filter=0)"], t[t.design == "kkl_learned"]
        if len(fixed) and len(free):
            learn.append((task, "kkl_learned", _by_seed(free), "lr_filter=0", _by_seed(fixed)))
        s, k = best_of(t, SEQUENCE), best_of(t, KKL)
        if s and k:
            seq.append((task, s[0], _by_seed(s[1]), k[0], _by_seed(k[1])))
        lin, (label, p) = best_of(t, LINEARIZING), chosen(t, "pf")
        if lin and len(p):
            pf.append((task, label, _by_seed(p), lin[0], _by_seed(lin[1])))
    _question(lines, "Does learning (A, B) help?",
              "kkl_learned with its filter learned (lr_filter = 1e-2) against the same observer with the task's filter "
              "kept (lr_filter = 0): the same windows, steps and map, paired over the seeds.", learn)
    poles = learned_poles(d)
    if len(poles):
        lines += ["", "## Where do the learned poles go?", "",
                  "Each pole's real part, initial (the task's filter) and learned, mean over the seeds (kkl_learned, "
                  "map mlp, lr_filter = 1e-2), and the H2 norm of (A, B) that Theorem 1's bound amplifies noise by:", "",
                  "| task | initial poles | learned poles | H2 initial | H2 learned |", "|---|---|---|---|---|"]
        for task in names:
            p = poles[(poles.task == task) & (poles.design == "kkl_learned")]
            if p.empty:
                continue
            m = p.groupby("pole")[["initial", "learned"]].mean()
            lines.append(f"| {task} | {', '.join(f'{v:.3g}' for v in m.initial)} | "
                         f"{', '.join(f'{v:.3g}' for v in m.learned)} | {p.h2_initial.mean():.3g} | "
                         f"{p.h2_learned.mean():.3g} |")
    _question(lines, "Do the sequence models beat the KKL structure?",
              "The sequence model (gru or ssm) of lowest validation loss against the KKL observer (mlp, wm, kkl_learned "
              "and its variants) of lowest validation loss, paired over the seeds.", seq)
    lines += ["", "Training cost, mean `fit_seconds` per run (one process; the stacked networks' share of their stack):",
              "", "| task | " + " | ".join((*KKL, *SEQUENCE)) + " |", "|---|" + "---|" * (len(KKL) + len(SEQUENCE))]
    for task in names:
        t = d[d.task == task]
        lines.append(f"| {task} | " + " | ".join(f"{chosen(t, x)[1].fit_seconds.mean():.3g}" if len(chosen(t, x)[1])
                                                  else "-" for x in (*KKL, *SEQUENCE)) + " |")
    _question(lines, "Does the particle filter close the gap where the EKF and UKF diverge?",
              "The particle filter against the linearizing filter (EKF or UKF) of lowest validation loss, paired over the "
              "seeds; the tables above count each filter's diverged runs.", pf)
    lines += ["", "## Cost", "", "| part | seconds |", "|---|---|"]
    lines += [f"| {k} | {v:.1f} |" for k, v in seconds.items()]
    (out_dir / "REPORT.md").write_text("\n".join(lines) + "\n")


def fig_filters(d: pd.DataFrame, out_dir: Path) -> list[Path]:
    """Score per design and task: each seed a point, the mean a bar."""
    names = tasks(d)
    cols = min(len(names), 4)
    rows = -(-len(names) // cols)
    fig, axes = plt.subplots(rows, cols, figsize=(3.4 * cols, 4.0 * rows), squeeze=False, sharey=True)
    for ax in axes.flat[len(names):]:
        ax.set_visible(False)
    for ax, task in zip(axes.flat, names):
        t = d[d.task == task]
        for i, design in enumerate(DESIGNS):
            _, e = chosen(t, design)
            if e.empty:
                continue
            ax.bar(i, e.score.mean(), color=f"C{i % 10}", alpha=0.5)
            ax.scatter(np.full(len(e), i), e.score, s=8, color=f"C{i % 10}")
        ax.set(yscale="log", title=task, xticks=range(len(DESIGNS)))
        ax.set_xticklabels(DESIGNS, rotation=90, fontsize=7)
        ax.axhline(1.0, color="k", lw=0.6)
    for ax in axes[:, 0]:
        ax.set_ylabel("score (1: the constant predictor)")
    fig.suptitle("Score per design and task (5 seeds; wm at its gamma, pf at its q and R's floor, by validation)")
    fig.tight_layout()
    return save_figure(fig, out_dir, "fig_filters")


def fig_poles(d: pd.DataFrame, out_dir: Path) -> list[Path]:
    """The learned poles' real parts against the task's (kkl_learned, map mlp): one point per pole and seed."""
    poles = learned_poles(d)
    poles = poles[poles.design == "kkl_learned"] if len(poles) else poles
    if poles.empty:
        return []
    fig, ax = plt.subplots(figsize=(5.2, 4.4))
    for i, (task, p) in enumerate(poles.groupby("task", sort=False)):
        ax.scatter(-p.initial, -p.learned, s=12, color=f"C{i % 10}", label=task)
    lim = [min(-poles.initial.max(), -poles.learned.max()) * 0.8, max(-poles.initial.min(), -poles.learned.min()) * 1.2]
    ax.plot(lim, lim, "k", lw=0.6)
    ax.set(xscale="log", yscale="log", xlabel="-Re(pole), the task's filter", ylabel="-Re(pole), learned",
           title="Learned poles against the task's")
    ax.legend(fontsize=6)
    fig.tight_layout()
    return save_figure(fig, out_dir, "fig_poles")


def draw(ok: pd.DataFrame, out_dir: Path) -> None:
    d = scored(ok)
    fig_filters(d, out_dir)
    fig_poles(d, out_dir)
