"""The learned-filters study's report: designs named from their settings, wm's gamma and the
best of a family chosen on validation only, and each question answered by paired tests."""

from __future__ import annotations

import numpy as np
import pandas as pd

from bench.studies.filters import best_of, chosen, scored, write_report


def _rows() -> pd.DataFrame:
    rng = np.random.default_rng(0)
    rows = []
    for seed in range(5):
        for method, extra, level in (("mlp", {}, 0.3), ("wm", {"gamma": 3.0}, 0.5), ("wm", {"gamma": 30.0}, 0.4),
                                     ("kkl_learned", {"method.lr_filter": 0.0, "method.map": "mlp"}, 0.6),
                                     ("kkl_learned", {"method.lr_filter": 0.01, "method.map": "mlp"}, 0.2),
                                     ("kkl_learned", {"method.lr_filter": 0.01, "method.map": "wm"}, 0.25),
                                     ("gru", {}, 0.9), ("ssm", {}, 1.1), ("ekf", {}, 0.05), ("ukf", {}, 0.06),
                                     ("pf", {"method.q": 1e-3, "method.r_floor": 1e-6}, 0.04),
                                     ("pf", {"method.q": 1e-2, "method.r_floor": 1e-6}, 0.03)):
            score = level * (1 + 0.05 * rng.standard_normal())
            rows.append({"status": "ok", "system": "vanderpol", "noise": 0.0, "seed": seed, "method": method,
                         "gamma": extra.get("gamma", np.nan), "method.lr_filter": extra.get("method.lr_filter", np.nan),
                         "method.map": extra.get("method.map", np.nan), "method.q": extra.get("method.q", np.nan),
                         "method.r_floor": extra.get("method.r_floor", np.nan), "rmse_x2": score, "trivial_rmse_x2": 1.0,
                         "val_mse": score ** 2 * (0.5 if method == "wm" and extra["gamma"] == 3.0 else 1.0),
                         "fit_seconds": 1.0, "diverged": False, "run_dir": "/nonexistent"})
    return pd.DataFrame(rows)


def test_designs_are_named_and_chosen_on_validation() -> None:
    d = scored(_rows())
    assert set(d.design) == {"mlp", "wm", "kkl_learned", "kkl_learned (lr_filter=0)", "kkl_learned-wm", "gru", "ssm",
                             "ekf", "ukf", "pf"}
    label, e = chosen(d, "wm")
    assert label == "wm (gamma=3)" and set(e.gamma) == {3.0}  # the lower validation loss, not the lower test score
    assert best_of(d, ("gru", "ssm"))[0] == "gru"
    assert chosen(d, "pf")[0] == "pf (q=0.01, r_floor=1e-06)"


def test_the_report_answers_each_question_with_paired_tests(tmp_path) -> None:
    write_report(tmp_path, _rows(), {"sweep": 1.0})
    text = (tmp_path / "REPORT.md").read_text()
    for title in ("Does learning (A, B) help?", "Do the sequence models beat the KKL structure?",
                  "Does the particle filter close the gap"):
        assert title in text
    learn = text.split("Does learning (A, B) help?")[1].split("##")[0]
    assert "| vanderpol | kkl_learned |" in learn and "| lower |" in learn  # 0.2 against 0.6, 5 seeds
    seq = text.split("Do the sequence models beat the KKL structure?")[1].split("##")[0]
    assert "higher" in seq  # gru (0.9) against kkl_learned (0.2), the KKL observer of lowest validation loss
    pf = text.split("Does the particle filter close the gap")[1].split("##")[0]
    assert "| pf (q=0.01, r_floor=1e-06) |" in pf  # its setting chosen on validation, as in the score table
