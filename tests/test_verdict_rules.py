"""Every verdict rule of the paper's REPORT on made-up tables: one where the rule must pass and,
per rule, one change that must make it fail (and leave the rule's text the same)."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from bench.studies.report import PAPER_BEST, fig2_claims, fig3_claims

GAMMAS = [1.0, 3.0, 10.0, 30.0, 100.0, 300.0, 1000.0]
SEEDS = range(5)


def fig2_table() -> pd.DataFrame:
    """Fig. 2 as the paper describes it: lip_sdp below gamma and rising, at most 300; validation
    loss U-shaped with its minimum at the paper's gamma per sigma, rising past it more at larger
    sigma; training loss falling with gamma; the bound above the loss."""
    rng = np.random.default_rng(0)
    rows = []
    for s in (1.0, 5.0, 10.0):
        best = np.log10(PAPER_BEST[s])
        for g in GAMMAS:
            for seed in SEEDS:
                jitter = 1 + 0.01 * seed + 1e-4 * rng.standard_normal()
                val = s * (1 + 0.5 * (np.log10(g) - best) ** 2) * jitter
                rows.append(dict(experiment="fig2", method="wm", status="ok", gamma=g, noise=s, test_noise=s,
                                 seed=seed, lip_sdp=0.5 * g ** 0.8 * jitter, val_mse=val,
                                 train_mse=s * (1 + 1 / g) * jitter, test_mse=val, gen_mse=val,
                                 bound=100 * val, bound_corrected=200 * val, lip_T=2.0, n_params=292))
    return pd.DataFrame(rows)


def fig3_table() -> pd.DataFrame:
    """Fig. 3: at low test noise the loss falls with gamma; at sigma >= 3 an interior optimum."""
    rows = []
    for s in (0.1, 1.0, 3.0, 10.0):
        for g in GAMMAS:
            for seed in SEEDS:
                lg = np.log10(g)
                loss = (1 / g if s < 1 else s * (1 + (lg - 1.5) ** 2)) * (1 + 0.01 * seed)
                rows.append(dict(experiment="fig3", method="wm", status="ok", gamma=g, noise=0.0, test_noise=s,
                                 seed=seed, test_mse=loss, val_mse=1 / g))
    return pd.DataFrame(rows)


def verdicts(rows: list[tuple[str, str, str, str]]) -> dict[str, str]:
    return {claim: verdict for claim, _, _, verdict in rows}


def passed(verdict: str) -> bool:
    return verdict.startswith(("reproduced", "holds"))


def _set(df: pd.DataFrame, where: pd.Series, col: str, value: object) -> pd.DataFrame:
    df = df.copy()
    df.loc[where, col] = value(df.loc[where]) if callable(value) else value
    return df


FIG2_BREAKS = {
    "Posterior LipSDP constants lie below the prior bound":
        lambda d: _set(d, d.gamma == 1.0, "lip_sdp", 1.5),
    "The posterior constant increases with the prior bound":
        lambda d: d.assign(lip_sdp=0.5 * (1000.0 / d.gamma) ** 0.8),
    "The posterior constant lags ever more behind the prior bound: at gamma = 1000 it does not exceed 300":
        lambda d: _set(d, d.gamma == 1000.0, "lip_sdp", lambda r: 400.0 + r.seed),
    "Small gamma underfits: relaxing it lowers training and validation loss":
        lambda d: _set(_set(d, d.gamma == 1.0, "val_mse", lambda r: 0.1 * r.noise), d.gamma == 1.0, "train_mse",
                       lambda r: 0.1 * r.noise),
    "Large gamma overfits (losses rise again), more so at larger noise":
        lambda d: _set(d, d.gamma == 1000.0, "val_mse", lambda r: 0.1 * r.noise * (1 + 0.01 * r.seed)),
    "The best gamma depends on the noise: 100 at sigma = 1, 30 at 5, 10 at 10":
        lambda d: _set(d, d.gamma == 1.0, "val_mse", lambda r: 0.1 * r.noise * (1 + 0.01 * r.seed)),
    "Theorem 1: R_S < R_hat_S + (L_S L_T + 1)^2 Delta (qualitative, conservative)":
        lambda d: d.assign(bound=0.5 * d.gen_mse),
}

FIG3_BREAKS = {
    "Noiselessly trained, low test noise: a larger L_S lowers the error over a large range":
        lambda d: _set(d, d.test_noise == 0.1, "test_mse", lambda r: r.gamma * (1 + 0.01 * r.seed)),
    "At high test noise (sigma >= 3) the bound matters strongly and must be tuned":
        lambda d: _set(d, d.test_noise >= 3, "test_mse", lambda r: r.gamma * (1 + 0.01 * r.seed)),
}


def test_every_rule_passes_on_the_papers_picture() -> None:
    f2, f3 = fig2_table(), fig3_table()
    v2 = verdicts(fig2_claims(f2, f2.iloc[:0]))
    v3 = verdicts(fig3_claims(f3, f3.iloc[:0]))
    for claim in FIG2_BREAKS:
        assert passed(v2[claim]), (claim, v2[claim])
    for claim in FIG3_BREAKS:
        assert passed(v3[claim]), (claim, v3[claim])


@pytest.mark.parametrize("claim", list(FIG2_BREAKS))
def test_each_fig2_rule_fails_when_its_claim_is_false(claim) -> None:
    broken = FIG2_BREAKS[claim](fig2_table())
    verdict = verdicts(fig2_claims(broken, broken.iloc[:0]))[claim]
    assert not passed(verdict), verdict


@pytest.mark.parametrize("claim", list(FIG3_BREAKS))
def test_each_fig3_rule_fails_when_its_claim_is_false(claim) -> None:
    broken = FIG3_BREAKS[claim](fig3_table())
    verdict = verdicts(fig3_claims(broken, broken.iloc[:0]))[claim]
    assert not passed(verdict), verdict


def test_a_rule_over_sigma_is_partly_reproduced_when_it_holds_at_some() -> None:
    f3 = fig3_table()
    broken = _set(f3, f3.test_noise == 10.0, "test_mse", lambda r: r.gamma * (1 + 0.01 * r.seed))
    claim = "At high test noise (sigma >= 3) the bound matters strongly and must be tuned"
    assert verdicts(fig3_claims(broken, broken.iloc[:0]))[claim] == "partly (σ=3 only)"
