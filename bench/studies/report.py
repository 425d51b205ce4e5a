"""``results/paper/REPORT.md``: one row per claim of the paper's case study (Sec. IV), with what
the paper says, what this suite measured (from ``runs.csv``) and a verdict by a stated rule."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd

from bench.studies.plot import PROTOCOLS


def _fmt(v: float) -> str:
    return f"{v:.3g}"


def _means(d: pd.DataFrame, by: str, col: str) -> pd.Series:
    return d.groupby(by)[col].mean()


def best_gamma_verdict(d: pd.DataFrame, claimed: float | None) -> tuple[list[float], str]:
    """The rule for a claimed best gamma, over the seeds of ``d`` (one noise level). The set of
    gamma whose mean validation loss is within one standard error of the best's (the paired
    difference to the best gamma, seed by seed: a seed fixes the data) is the set the data cannot
    tell from the best. The claim is "reproduced" if the claimed gamma is in that set, "not
    reproduced" if a paired t-test at the 5 % level finds it worse than the best, "undecided"
    otherwise."""
    from scipy import stats

    v = d.pivot_table(index="seed", columns="gamma", values="val_mse")
    best = v.mean().idxmin()

    def diff(g: float) -> tuple[float, float, int]:
        x = (v[g] - v[best]).dropna()
        return float(x.mean()), float(x.std(ddof=1) / np.sqrt(len(x))) if len(x) > 1 else np.inf, len(x)

    near = [float(g) for g in v.columns if g == best or diff(g)[0] <= diff(g)[1]]
    if claimed is None or claimed not in v.columns:
        return near, "undecided"
    if claimed in near:
        return near, "reproduced"
    mean, se, n = diff(claimed)
    worse = mean > 0 if se == 0 else 2 * stats.t.sf(mean / se, n - 1) < 0.05
    return near, "not reproduced" if worse else "undecided"


PAPER_BEST = {1.0: 100.0, 5.0: 30.0, 10.0: 10.0}


def _worse(a: pd.Series, b: pd.Series) -> bool:
    """A paired t-test over seeds (5 %) finds a above b (a family of one: no correction)."""
    return _worse_each([(a, b)])[0]


def _worse_each(pairs: list[tuple[pd.Series, pd.Series]]) -> list[bool]:
    """For each ``(a, b)`` of a family, whether a paired t-test over seeds finds a above b after
    Holm's correction over the family (5 %)."""
    from bench.studies.stats import family_verdicts, paired_test

    return [v == "higher" for v in family_verdicts([paired_test(a, b) for a, b in pairs])[0]]


def _by_seed(d: pd.DataFrame, gamma: float, col: str) -> pd.Series:
    return d[d.gamma == gamma].set_index("seed")[col]


def _over_sigma(flags: list[tuple[float, bool]]) -> str:
    if all(f for _, f in flags):
        return "reproduced"
    if any(f for _, f in flags):
        return "partly (" + ", ".join(f"σ={s:g}" for s, f in flags if f) + " only)"
    return "not reproduced"


def fig2_claims(f2: pd.DataFrame, failed: pd.DataFrame) -> list[tuple[str, str, str, str]]:
    """The claims read off Fig. 2 for one protocol's runs (ok rows ``f2``; ``failed`` its failed
    rows, counted). Every comparison between gammas is a paired t-test over the seeds at 5 %."""
    rows = []
    seeds = f"{f2.seed.nunique()} seeds"
    lost = (f"; {len(failed)} run{'s' if len(failed) > 1 else ''} failed ({', '.join(sorted(set(failed.status)))}: "
            + ", ".join(f"γ={r.gamma:g} σ={r.noise:g} seed {r.seed}" for r in failed.itertuples())
            + "; the reason in each metrics.json), left out" if len(failed) else "")
    ratio = (f2.lip_sdp / f2.gamma).max()
    rows.append(("Posterior LipSDP constants lie below the prior bound", "L_S < gamma for every gamma",
                 f"max lip_sdp / gamma = {ratio:.4f} over {len(f2)} runs ({seeds}){lost}",
                 "reproduced" if ratio <= 1 + 1e-5 else "not reproduced"))
    mono, texts = [], []
    for s, d in f2.groupby("noise"):
        m = _means(d, "gamma", "lip_sdp")
        gammas = list(m.index)
        steps = list(zip(gammas, gammas[1:]))
        found = _worse_each([(_by_seed(d, g0, "lip_sdp"), _by_seed(d, g, "lip_sdp")) for g0, g in steps])
        falls = [g for (_, g), fell in zip(steps, found) if fell]
        mono.append((s, not falls))
        texts.append(f"σ={s:g}: " + ", ".join(f"{g:g}→{_fmt(v)}" for g, v in m.items()))
    rows.append(("The posterior constant increases with the prior bound", "L_S rises with gamma",
                 "mean lip_sdp by gamma (a fall counts only if a paired t-test finds it, after Holm's correction over "
                 "the steps of its σ): " + "; ".join(texts),
                 _over_sigma(mono)))
    top = f2[f2.gamma == f2.gamma.max()]
    mx, mean = top.lip_sdp.max(), top.lip_sdp.mean()
    rows.append(("The posterior constant lags ever more behind the prior bound: at gamma = 1000 it does not "
                 "exceed 300", "L_S <= 300 at gamma = 1000",
                 f"lip_sdp at gamma = {top.gamma.max():g}: mean {_fmt(mean)}, max {_fmt(mx)} "
                 "(per σ: " + ", ".join(f"{s:g}: {_fmt(v)}" for s, v in top.groupby("noise").lip_sdp.mean().items()) + ")",
                 "reproduced" if mx <= 300 else "partly (the mean, not every seed)" if mean <= 300 else "not reproduced"))
    under, over, best = [], [], {}
    for s, d in f2.groupby("noise"):
        v = _means(d, "gamma", "val_mse")
        best[s] = g_best = v.idxmin()
        g0, g1 = v.index.min(), v.index.max()
        under.append((s, _worse(_by_seed(d, g0, "val_mse"), _by_seed(d, g_best, "val_mse"))
                      and _worse(_by_seed(d, g0, "train_mse"), _by_seed(d, _means(d, "gamma", "train_mse").idxmin(), "train_mse")),
                      v[g0], v.min()))
        over.append((s, _worse(_by_seed(d, g1, "val_mse"), _by_seed(d, g_best, "val_mse")), v[g1] / v.min()))
    rows.append(("Small gamma underfits: relaxing it lowers training and validation loss",
                 "losses fall as gamma grows from 1",
                 "; ".join(f"σ={s:g}: val {_fmt(a)} at γ=1 vs min {_fmt(b)}" for s, _, a, b in under)
                 + " (γ=1 worse than the best by a paired t-test, in both losses)",
                 _over_sigma([(s, f) for s, f, _, _ in under])))
    grows = bool(np.all(np.diff([r for _, _, r in over]) > 0))
    rises = _over_sigma([(s, f) for s, f, _ in over])
    rows.append(("Large gamma overfits (losses rise again), more so at larger noise",
                 "val loss rises past an optimum; stronger at larger sigma",
                 "val(γ=max)/min over γ: " + ", ".join(f"σ={s:g}: {r:.3f}" for s, _, r in over)
                 + " (a rise counts if a paired t-test finds γ=max worse than the best)",
                 rises if rises != "reproduced" else ("reproduced" if grows else "partly (rises, but not more with σ)")))
    verdicts, parts = [], []
    for s, d in f2.groupby("noise"):
        near, verdict = best_gamma_verdict(d, PAPER_BEST.get(float(s)))
        verdicts.append(verdict)
        parts.append(f"σ={s:g}: best γ={best[s]:g}, within one SE {{{', '.join(f'{g:g}' for g in near)}}} "
                     f"(paper {PAPER_BEST.get(float(s), float('nan')):g}: {verdict})")
    overall = ("reproduced" if all(v == "reproduced" for v in verdicts) else
               "not reproduced" if all(v == "not reproduced" for v in verdicts) else
               "partly (" + ", ".join(f"σ={s:g} {v}" for s, v in zip(sorted(best), verdicts)) + ")")
    rows.append(("The best gamma depends on the noise: 100 at sigma = 1, 30 at 5, 10 at 10", "100 / 30 / 10",
                 "mean val loss over seeds; " + "; ".join(parts), overall))
    b = f2.bound / f2.gen_mse
    corrected = (f2.bound_corrected / f2.gen_mse) if "bound_corrected" in f2 else b * np.nan
    rows.append(("Theorem 1: R_S < R_hat_S + (L_S L_T + 1)^2 Delta (qualitative, conservative)",
                 "an upper bound, said to be conservative",
                 f"bound / measured R_S: min {_fmt(b.min())}, median {_fmt(b.median())}; as corrected "
                 f"(bound_corrected): min {_fmt(corrected.min())}, median {_fmt(corrected.median())} "
                 f"(lip_T median {_fmt(f2.lip_T.median())}, an estimate that grows with the sample: see below)",
                 "holds (vacuous in size)" if b.min() >= 1 and not corrected.min() < 1 else "violated"))
    rows.append(exact_row(f2))
    return rows


def exact_row(f2: pd.DataFrame) -> tuple[str, str, str, str]:
    """How far LipSDP (and the sampled lower bound) sit from the exact constant, per gamma."""
    d = f2[f2.lip_exact.notna()] if "lip_exact" in f2 else f2.iloc[:0]
    claim = "(beyond the paper) How conservative is LipSDP? lip_sdp / lip_exact, the exact constant by linear regions"
    if d.empty:
        return claim, "not in the paper", "no lip_exact in these rows", "not measured"
    r = (d.lip_sdp / d.lip_exact).groupby(d.gamma)
    lo = (d.lip_exact / d.lip_lower).median()
    inside = bool(((d.lip_lower <= d.lip_exact * (1 + 1e-9)) & (d.lip_exact <= d.lip_sdp * (1 + 1e-9))).all())
    measured = (f"median / max over {len(d)} networks ({d.seed.nunique()} seeds, σ {_values(d, 'noise')}), by γ: "
                + ", ".join(f"{g:g}: {m:.3f} / {x:.3f}" for g, m, x in zip(r.median().index, r.median(), r.max()))
                + f"; lip_exact / lip_lower median {lo:.3f}; median time {d.lip_exact_seconds.median():.2f} s")
    return claim, "not in the paper", measured, ("measured; lip_lower ≤ lip_exact ≤ lip_sdp on every row" if inside
                                                 else "measured; the bracket fails on some row")


def fig3_claims(f3: pd.DataFrame, failed: pd.DataFrame) -> list[tuple[str, str, str, str]]:
    rows = []
    lost = (f"; {len(failed)} run{'s' if len(failed) > 1 else ''} failed ({', '.join(sorted(set(failed.status)))}: "
            + ", ".join(sorted({f"γ={r.gamma:g} seed {r.seed}" for r in failed.itertuples()}))
            + ", every test σ), left out" if len(failed) else "")
    low = f3[f3.test_noise == f3.test_noise.min()]
    m = _means(low, "gamma", "test_mse")
    k = int(np.argmin(m.values))
    rows.append(("Noiselessly trained, low test noise: a larger L_S lowers the error over a large range",
                 "roughly monotone decrease in gamma",
                 f"σ={low.test_noise.min():g}: " + ", ".join(f"{g:g}→{_fmt(v)}" for g, v in m.items()) + lost,
                 "reproduced" if k >= 3 and np.all(np.diff(m.values[:k + 1]) <= 0) else "not reproduced"))
    parts, strong = [], []
    for s, d in f3.groupby("test_noise"):
        mm = _means(d, "gamma", "test_mse")
        parts.append(f"σ={s:g}: best γ={mm.idxmin():g}, max/min {mm.max() / mm.min():.2f}")
        if s >= 3:
            strong.append((s, interior_optimum(d)))
    rows.append(("At high test noise (sigma >= 3) the bound matters strongly and must be tuned",
                 "strong dependence, interior optimum", "; ".join(parts)
                 + " (an interior optimum: the best γ is neither end of the grid, and both ends are worse "
                   "than it by a paired t-test)",
                 _over_sigma(strong) if strong else "not reproduced"))
    return rows


def interior_optimum(d: pd.DataFrame, col: str = "test_mse") -> bool:
    """Whether the mean of ``col`` over seeds is least at a γ strictly inside the grid, and both
    ends of the grid are worse than that γ by a paired t-test over seeds."""
    mm = _means(d, "gamma", col)
    g_best, lo, hi = mm.idxmin(), mm.index.min(), mm.index.max()
    if not lo < g_best < hi:
        return False
    best = _by_seed(d, g_best, col)
    return _worse(_by_seed(d, lo, col), best) and _worse(_by_seed(d, hi, col), best)


def protocol_claims(df: pd.DataFrame, exp2: str, exp3: str | None) -> list[tuple[str, str, str, str]]:
    """The claims of Figs. 2 and 3 for one training protocol (empty where it was not run)."""
    from bench.studies.plot import usable

    ok = usable(df)
    f2, f3 = ok[ok.experiment == exp2], ok[ok.experiment == exp3] if exp3 else ok.iloc[:0]
    rows = fig2_claims(f2, df[(df.experiment == exp2) & (df.status != "ok")]) if len(f2) else []
    return rows + (fig3_claims(f3, df[(df.experiment == exp3) & (df.status != "ok")]) if len(f3) else [])


def shared_claims(df: pd.DataFrame) -> list[tuple[str, str, str, str]]:
    """The claims that do not depend on the wm training protocol (or were run under one only)."""
    from bench.studies.plot import best_by_validation, usable

    ok = usable(df)
    f2, f3, f4 = (ok[ok.experiment == e] for e in ("fig2", "fig3", "fig4"))
    ref2, ref3 = ok[ok.experiment == "fig2_ref"], ok[ok.experiment == "fig3_ref"]
    rows = []
    wm_all = ok[ok.method == "wm"]
    if len(wm_all):
        n = int(wm_all.n_params.iloc[0])
        rows.append(("The 2 x 8 Wang-Manchester network has 292 parameters", "292 parameters",
                     f"n_params = {n}", "reproduced" if n == 292 else "not reproduced"))
        sec = wm_all.lip_seconds.median()
        rows.append(("LipSDP (cvxpy) takes about 1.5 s for this network", "about 1.5 s",
                     f"median {sec:.3f} s over {len(wm_all)} trained networks (verified bound; "
                     f"cvxpy/CVXOPT)", "reproduced (faster)" if sec <= 1.5 else "not reproduced"))
    if len(f3) and len(ref3):
        g = best_by_validation(f3)
        w = f3[f3.gamma == g].groupby("test_noise").test_mse.mean()
        all3 = df[(df.experiment == "fig3_ref") & df.method.isin(["ekf", "ukf"])]
        lost = (all3.status != "ok") | (all3["diverged"].fillna(False).astype(bool) if "diverged" in all3 else False)

        honest = df[(df.experiment == "fig3_ref_honest") & df.method.isin(["ekf", "ukf"])]

        def filt(rows: pd.DataFrame, method: str, s: float) -> str:
            d = rows[(rows.method == method) & (rows.test_noise == s)]
            bad = (d.status != "ok") | (d["diverged"].fillna(False).astype(bool) if "diverged" in d else False)
            kept, done = d[~bad], d[d.status == "ok"]
            text = _fmt(kept.test_mse.mean()) if len(kept) else "-"
            if len(kept) == len(d):
                return text
            with_them = f"; with them {_fmt(done.test_mse.mean())}" if len(done) > len(kept) else ""
            return f"{text} ({len(d) - len(kept)}/{len(d)} diverged{with_them})"

        rows.append(("(beyond the paper) The EKF and UKF with the true model as references, told the test "
                     "sigma (R = σ², q tuned per test σ on held-out seeds)", "not in the paper",
                     f"test loss EKF / UKF vs wm (Adam) at γ = {g:g} (its lowest validation loss): " + ", ".join(
                         f"σ={s:g}: {filt(all3, 'ekf', s)} / {filt(all3, 'ukf', s)} vs {_fmt(w[s])}" for s in w.index)
                     + f"; {int(lost.sum())} of {len(all3)} filter runs diverged (reasons in their "
                     "metrics.json), left out of the means", "measured"))
        if len(honest):
            n_lost = int(((honest.status != "ok") | honest["diverged"].fillna(False).astype(bool)).sum())
            rows.append(("(beyond the paper) The same filters told no more than the learned observers: the "
                         "training noise (σ = 0: R at its floor 1e-6, q tuned for the lowest σ), "
                         "`method.noise_from=train`", "not in the paper",
                         "test loss EKF / UKF vs wm (Adam) at γ = " + f"{g:g}: " + ", ".join(
                             f"σ={s:g}: {filt(honest, 'ekf', s)} / {filt(honest, 'ukf', s)} vs {_fmt(w[s])}"
                             for s in w.index)
                         + f"; {n_lost} of {len(honest)} diverged, left out. Both variants know the model's equations; "
                         "the learned observers know neither the model nor the test noise", "measured"))
    if len(f4):
        r = f4.set_index("test_noise").test_rmse.sort_index()
        rows.append(("Fig. 4: at low sigma the estimates track the states; the error grows with sigma",
                     "qualitative", "test RMSE (γ=10, seed 0, Adam): " + ", ".join(
                         f"σ={s:g}: {_fmt(v)}" for s, v in r.items()),
                     "reproduced" if np.all(np.diff(r.values) > 0) else "not reproduced"))
    if len(ref2) and len(f2):
        m = ref2.groupby(["noise", "method"]).val_mse.mean().unstack()
        w = f2.groupby(["noise", "gamma"]).val_mse.mean().groupby("noise").min()
        rows.append(("(beyond the paper) Unconstrained and product-of-norms MLPs at the same noise",
                     "not in the paper", "all trained by Adam; " + "; ".join(
                         f"σ={s:g}: val mlp {_fmt(m.loc[s, 'mlp'])}, pon {_fmt(m.loc[s, 'pon'])}, "
                         f"best wm {_fmt(w[s])}" for s in m.index), "measured"))
    nz7 = ok[ok.experiment == "fig2_nz7"]
    if len(nz7) and len(f2):
        rows.append(filter_dimension(f2, nz7))
    return rows


def claims(df: pd.DataFrame) -> list[tuple[str, str, str, str]]:
    """Every (claim, the paper, measured, verdict) row of the report: the shared ones, then each
    protocol's."""
    return shared_claims(df) + [r for p in PROTOCOLS for r in protocol_claims(df, p.fig2, p.fig3)]


def filter_dimension(f2: pd.DataFrame, nz7: pd.DataFrame) -> tuple[str, str, str, str]:
    """n_z = 7 against the paper's 4 on the Fig. 2 protocol: the paired validation-loss
    difference per (sigma, gamma) over seeds, and the medians of lip_T and of the bounds."""
    from bench.studies.stats import family_verdicts, paired_test

    tests = []
    for (s, g), d7 in nz7.groupby(["noise", "gamma"]):
        d4 = f2[(f2.noise == s) & (f2.gamma == g)].set_index("seed").val_mse
        tests.append(paired_test(d7.set_index("seed").val_mse, d4))
    verdicts, raw = family_verdicts(tests)  # Holm over the (σ, γ) cells
    lower, higher = verdicts.count("lower"), verdicts.count("higher")
    uncorrected = ("" if verdicts == raw else
                   f" (uncorrected: lower at {raw.count('lower')}, higher at {raw.count('higher')})")
    best4 = f2.groupby(["noise", "gamma"]).val_mse.mean().groupby("noise").min()
    best7 = nz7.groupby(["noise", "gamma"]).val_mse.mean().groupby("noise").min()
    med = {k: (float(f2[k].median()), float(nz7[k].median())) for k in ("lip_T", "bound", "bound_corrected")
           if k in f2 and k in nz7}
    measured = (f"val loss, n_z = 7 against 4 at equal (σ, γ) (paired t-test over seeds, 5 %, Holm over the cells): "
                f"lower at {lower}, higher at {higher}, no difference at {len(verdicts) - lower - higher} of "
                f"{len(verdicts)}{uncorrected}; best mean "
                "val loss per σ 4 → 7: " + ", ".join(f"σ={s:g}: {_fmt(best4[s])} → {_fmt(best7.get(s, np.nan))}"
                                                      for s in best4.index)
                + "; medians 4 → 7: " + ", ".join(f"{k} {_fmt(a)} → {_fmt(b)}" for k, (a, b) in med.items()))
    def falls(k: str) -> str:
        return f"{k} {'falls' if k in med and med[k][1] < med[k][0] else 'does not fall'}"

    return ("(beyond the paper) n_z = 4 is below the KKL existence condition 2n + 1 = 7: does n_z = 7 change "
            "the loss, lip_T and the bound?", "not in the paper (the report blamed the vacuous bound on n_z = 4)",
            measured, f"measured: n_z = 7 lowers the val loss at {lower} of {len(verdicts)} settings (raises it at "
            f"{higher}); {falls('lip_T')}; {falls('bound')}")


def heldout_bound_lines(df: pd.DataFrame) -> list[str]:
    """The valid held-out bound beside the measured test loss, per protocol and sigma, for wm at
    every gamma (means over seeds)."""
    from bench.studies.plot import usable

    ok = usable(df)
    wm = ok[(ok.method == "wm") & ok.experiment.isin(["fig2", "fig2_sgd", "fig3", "fig3_sgd"])]
    if "bound_heldout" not in wm or wm.bound_heldout.isna().all():
        return []
    lines = ["", "## Which bound is valid, under which assumptions", "",
             "`bound` (eq. 23 as printed) and `bound_corrected` (its slips repaired) are evaluated on the training "
             "sample of the trained network: not a 1 − α statement for it (the network is fitted to those samples, "
             "which are instants of one trajectory; docs/theorem1.md). `bound_heldout` is valid at 1 − α = "
             f"{1 - float(wm.alpha.iloc[0]):g}: Hoeffding over the {int(ok['data.n_test'].iloc[0]) if 'data.n_test' in ok else 3} "
             "independent test trajectories' losses for the fixed network, each truncated at the range B = "
             "(D + ‖S(0)‖ + L_S Z)², fixed before the test is drawn: the certified constant and the largest ‖x‖ and "
             "‖z‖ of the training sample. It bounds the expected truncated test loss at the test noise, which is the "
             "expected loss wherever the test stays within the training sample's norms (metrics.json counts the "
             "truncated trajectories). Means over seeds:", "",
             "| experiment | σ (test) | γ | test loss | bound_heldout | bound_heldout / test loss | bound_corrected |",
             "|---|---|---|---|---|---|---|"]
    for (exp, s, g), d in wm.groupby(["experiment", "test_noise", "gamma"]):
        if g not in (1.0, 10.0, 100.0, 1000.0):
            continue
        lines.append(f"| {exp} | {s:g} | {g:g} | {_fmt(d.test_mse.mean())} | {_fmt(d.bound_heldout.mean())} | "
                     f"{d.bound_heldout.mean() / d.test_mse.mean():.3g} | {_fmt(d.bound_corrected.mean())} |")
    ratio = wm.bound_heldout / wm.test_mse
    lines += ["", f"Over all {len(wm)} wm rows of these experiments, bound_heldout / test loss: median {_fmt(ratio.median())}, "
              f"max {_fmt(ratio.max())}; it is loose (the certified constant times ‖z‖ sets the loss's range) but "
              "valid as stated, and it grows with γ through L_S."]
    return lines


def validation_agreement(df: pd.DataFrame) -> list[str]:
    """Spearman's rank correlation across gamma between mean validation and mean test loss, per
    protocol and noise level (the paper's split: validation instants drawn among the training
    trajectory's)."""
    from bench.studies.plot import usable
    from bench.studies.stats import val_test_agreement

    ok = usable(df)
    lines = ["", "## Does validation predict test?", "",
             "The paper's split (`data.val_split=instants`, kept for the reproduction): a random fifth of the m "
             "instants of the one training trajectory validates. Spearman's rank correlation across γ between the "
             "mean validation loss and the mean test loss, per σ (Fig. 2: trained and tested at σ; Fig. 3: trained "
             "noiselessly, so one validation loss per network, tested at each σ):", "",
             "| experiment | " + " | ".join(["σ", "rank correlation"]) + " |", "|---|---|---|"]
    for exp in ("fig2", "fig2_sgd", "fig3", "fig3_sgd"):
        d = ok[(ok.experiment == exp) & (ok.method == "wm")]
        for s, ds in d.groupby("test_noise"):
            rho, _, n = val_test_agreement(ds)
            if n >= 3:
                lines.append(f"| {exp} | {s:g} | {rho:.2f} |")
    return lines


def init_variant_lines(df: pd.DataFrame) -> list[str]:
    """The labelled initialization variant at gamma = 1000 beside the paper's SGD runs."""
    lines = []
    for base, variant, by in (("fig2_sgd", "fig2_sgd_init", "noise"), ("fig3_sgd", "fig3_sgd_init", "test_noise")):
        a = df[(df.experiment == base) & (df.gamma == 1000.0)]
        b = df[df.experiment == variant]
        if not len(b):
            continue
        if not lines:
            lines = ["", "| experiment | σ | runs failed (default init) | runs failed (unit_gain) | mean test loss "
                     "(default, ok runs) | mean test loss (unit_gain) |", "|---|---|---|---|---|---|"]
        for s in sorted(b[by].unique()):
            da, db = a[a[by] == s], b[b[by] == s]
            lines.append(f"| {base} / {variant} | {s:g} | {int((da.status != 'ok').sum())} of {len(da)} | "
                         f"{int((db.status != 'ok').sum())} of {len(db)} | {_fmt(da[da.status == 'ok'].test_mse.mean())} | "
                         f"{_fmt(db[db.status == 'ok'].test_mse.mean())} |")
    return lines


def _values(d: pd.DataFrame, col: str) -> str:
    if col not in d:
        return "?"
    vals = list(d[col].dropna().unique())
    try:
        vals = sorted(vals)  # numbers in order
    except TypeError:
        vals = sorted(vals, key=str)
    return " / ".join(f"{v:g}" if isinstance(v, (int, float, np.number)) else str(v) for v in vals)


def setup(df: pd.DataFrame) -> str:
    """The setup paragraph, read from the table's own setting columns (what was run, not what
    was meant to be run): the data of the Figs. 2-3 wm rows, then each protocol's training."""
    exps = [e for p in PROTOCOLS for e in (p.fig2, p.fig3) if e]
    wm = df[(df.method == "wm") & df.experiment.isin(exps)]
    if wm.empty:
        return "Setup: no wm runs of Figs. 2-3 in this table."
    tt, burn = wm["data.t_test"].astype(float), wm["data.burn_in"].astype(float)
    text = (f"Setup, from the table's setting columns of the Fig. 2-3 wm rows: t in [0, {_values(wm, 'data.t_end')}], "
            f"dt = {_values(wm, 'data.dt')}, m = {_values(wm, 'data.m')} samples after a burn-in of "
            f"{_values(wm, 'data.burn_in')}, validation fraction {_values(wm, 'data.val_fraction')}, A = "
            f"{_values(wm, 'kkl.A')}, B = {_values(wm, 'kkl.B')}, hidden {_values(wm, 'hidden')}. Noise σ is per "
            f"sample at dt (continuous intensity σ²·dt). Test sets: {_values(wm, 'data.n_test')} fresh trajectories "
            f"of {_values(wm, 'data.t_test')} time units, {'/'.join(f'{v:g}' for v in sorted((tt - burn).unique()))} "
            "scored after the burn-in. Training, per protocol (the paper: SGD at lr 1e-3, no batch size given):")
    lines = [text, ""]
    for p in PROTOCOLS:
        d = wm[wm.experiment.isin([p.fig2, p.fig3])]
        if d.empty:
            lines.append(f"- {p.header}: not in this table.")
            continue
        n = d.groupby(["experiment", "gamma", "noise", "test_noise"]).seed.nunique().rename("n").to_frame()
        lines.append(f"- {p.header} ({', '.join(e for e in (p.fig2, p.fig3) if e and (d.experiment == e).any())}): "
                     f"{_values(d, 'optimizer')} at lr {_values(d, 'train.lr')} (schedule {_values(d, 'train.schedule')}), "
                     f"{_values(d, 'epochs')} epochs, batch {_values(d, 'train.batch_size')}; seeds per point "
                     f"{_values(n, 'n')}; training {d.fit_seconds.sum():.0f} s in all ({d.drop_duplicates('run_id').fit_seconds.median():.2f} s "
                     "median per network, a network's share of its stack).")
    return "\n".join(lines)


def lip_T_growth(out_dir: Path) -> list[str]:
    """lip_T (the immersion's estimated Lipschitz constant, max pairwise ratio) on nested
    subsamples of the shipped noiseless sample (``sample.csv``): an estimate, not a certified
    constant, that grows with the sample."""
    path = out_dir / "sample.csv"
    if not path.exists():
        return []
    from bench.certificates.bound import immersion_lipschitz

    s = pd.read_csv(path)
    x = s[[c for c in s.columns if c.startswith("x")]].to_numpy()
    z = s[[c for c in s.columns if c.startswith("z")]].to_numpy()
    order = np.random.default_rng(0).permutation(len(x))
    sizes = [m for m in (125, 250, 500, 1000, 2000, 4000) if m <= len(x)]
    values = [immersion_lipschitz(z[order[:m]], x[order[:m]]) for m in sizes]
    return ["", "## lip_T grows with the sample", "",
            "Theorem 1 needs the immersion's Lipschitz constant L_T; `lip_T` estimates it by the largest "
            "ratio ‖z_i − z_j‖ / ‖x_i − x_j‖ over pairs of the noiseless sample, which can only grow as "
            "pairs are added. On nested random subsamples of `sample.csv` (Fig. 1's sample, seed 0):", "",
            "| m | " + " | ".join(str(m) for m in sizes) + " |", "|---|" + "---|" * len(sizes),
            "| lip_T | " + " | ".join(_fmt(v) for v in values) + " |", "",
            "So the bound's (L_S L_T + 1)² factor is a lower estimate of what the theorem needs."]


def write_report(out_dir: Path, df: pd.DataFrame, timings: dict[str, float],
                 body: list[str] | None = None) -> Path:
    """REPORT.md from the tables alone (``runs.csv`` and ``timings.csv``): regenerated from the
    same tables it is the same bytes. ``body`` is :func:`report_body` of the same table, if the
    caller computed it already (while the figures were drawn)."""
    lines = (report_body(out_dir, df) if body is None else body) + wall_time(timings)
    path = out_dir / "REPORT.md"
    path.write_text("\n".join(lines) + "\n")
    return path


def wall_time(timings: dict[str, float]) -> list[str]:
    """The report's last section, from ``timings.csv``: the default run's total and its batched
    sweep's seconds, and the experiments run apart (``--only``)."""
    wall = timings.get("total", float("nan"))
    sweep = f"; its one batched sweep of every experiment {timings['sweep']:.0f} s" if "sweep" in timings else ""
    apart = {k: v for k, v in timings.items() if k not in ("total", "sweep")}
    return ["", "## Wall time", "",
            f"Total {wall:.0f} s for the default run (every experiment but fig2_sgd1{sweep}). "
            + "Run apart (`--only`): " + (", ".join(f"{k} {v:.0f} s" for k, v in apart.items()) or "none") + "."]

def report_body(out_dir: Path, df: pd.DataFrame) -> list[str]:
    """REPORT.md's lines up to its wall time: every claim, computed from ``df``."""
    code = ", ".join(sorted(set(df.code_version.dropna()))) or "unknown"
    sources = ", ".join(sorted(set(df.source_hash.dropna()))) if "source_hash" in df else ""
    lines = [
        "# Reproduction report: Tang, Lipschitz-bounded KKL observers (Sec. IV, Lorenz)",
        "",
        f"Written by `python -m bench.paper` (code {code}; source hashes {sources}); every number below is computed "
        "from `runs.csv` in this folder by `bench/report.py`, with the verdict rules below. "
        f"{len(df)} runs, {int((df.status == 'ok').sum())} ok.",
        "",
        setup(df),
        "",
        "## The claims of Figs. 2 and 3, per training protocol",
        "",
        "The paper trains by SGD at lr 1e-3 without giving a batch size; the suite's default is Adam. "
        "Each protocol's verdict (its numbers in the sections below):",
        "",
    ]
    per = {p.key: protocol_claims(df, p.fig2, p.fig3) for p in PROTOCOLS}
    order = list(dict.fromkeys(c for rows in per.values() for c, *_ in rows))
    paper = {c: p for rows in per.values() for c, p, *_ in rows}
    verdict = {key: {c: v for c, _, _, v in rows} for key, rows in per.items()}
    if not order:  # a partial run (--only fig1, ...): no claim of Figs. 2 and 3 to weigh
        ran = ", ".join(sorted(set(df.experiment.dropna()))) or "none"
        lines += [f"None of these claims was run: this table holds the experiments {ran}; "
                  "`python -m bench.paper` runs them all."]
    else:
        lines += ["| claim | the paper | " + " | ".join(p.header for p in PROTOCOLS) + " |",
                  "|---|---|" + "---|" * len(PROTOCOLS)]
    for c in order:
        lines.append(f"| {c} | {paper[c]} | " + " | ".join(verdict[p.key].get(c, "not run") for p in PROTOCOLS) + " |")
    counted = {k: sum(v.startswith("reproduced") for c, v in verdict[k].items() if not c.startswith("(beyond"))
               for k in per}
    of = {k: sum(1 for c in verdict[k] if not c.startswith("(beyond")) for k in per}
    nearest = max((p for p in PROTOCOLS if of[p.key]), key=lambda p: counted[p.key] / of[p.key], default=None)
    if nearest is not None:
        lines += ["", "Claims of the paper reproduced (of those each protocol ran): "
                  + ", ".join(f"{p.header} {counted[p.key]} of {of[p.key]}" for p in PROTOCOLS if of[p.key])
                  + f"; nearest the paper by that share: {nearest.header}."]
    for p in PROTOCOLS:
        if not per[p.key]:
            continue
        lines += ["", f"### Measured: {p.header}", "", "| claim | measured | verdict |", "|---|---|---|"]
        lines += [f"| {c} | {m} | {v} |" for c, _, m, v in per[p.key]]
    lines += ["", "## Claims that do not depend on the protocol", ""]
    shared = shared_claims(df)
    lines += ["| claim | the paper | measured | verdict |", "|---|---|---|---|"] if shared else ["None was run."]
    for c, p, m, v in shared:
        lines.append(f"| {c} | {p} | {m} | {v} |")
    lines += ["", "Rules. Every comparison between two γ (or two settings) is a paired t-test over the seeds "
              "(which share their data) at 5 %: a loss *rises* or *falls* only when the test says so. Where a claim "
              "counts several such tests (the falls of lip_sdp along the γ grid of one σ, the cells of n_z = 7 "
              "against 4), the tests are corrected by Holm's method over that family. The best-γ "
              "claim: per σ, the set of γ whose mean validation loss is within one standard error of the best γ's "
              "(the paired difference) is what the data cannot tell from the best; the paper's γ is *reproduced* "
              "if it is in that set, *not reproduced* if the paired t-test finds it worse than the best, "
              "*undecided* otherwise. A claim over three σ is *partly* reproduced when it holds at some. Failed "
              "runs and runs flagged diverged (the `diverged` column: one rule for every observer, filters and "
              "networks alike) are left out of every mean and counted; the filters' rows give their mean with the "
              "flagged runs too."]
    lines += lip_T_growth(out_dir)
    lines += heldout_bound_lines(df)
    lines += validation_agreement(df)
    from bench.studies.divergence import summary as divergence_summary

    lines += divergence_summary(out_dir / "divergence.csv")
    lines += init_variant_lines(df)
    lines += ["", "## Why numbers differ", "",
              "- The paper reports one run per point and does not give its batch size, initial "
              "conditions or noise convention; we use 5 seeds, batch 64, a box of initial "
              "conditions around the attractor, and σ per sample at dt.",
              "- The paper's SGD at lr 1e-3 (`train=paper`) is run at batch 64 and at batch 1; the "
              "suite's default is Adam. The loss levels, and hence where over- and underfitting set in, "
              "depend on the protocol (the table above).",
              "- The theorem's bound uses lip_T estimated from sample pairs (a lower estimate that "
              "grows with the sample: above), with n_z = 4 below the 2n + 1 = 7 of the existence "
              "result; the n_z = 7 row above measures what the filter dimension changes. The bound is "
              "far above the measured loss, as the paper's Remark 1 anticipates."]
    return lines
