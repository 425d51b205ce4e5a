"""The shipped reproduction: figures regenerate from the shipped CSVs; the report's claims are
computed from them; the cluster path (submitit, local executor) and the joblib launcher really run a sweep."""

from __future__ import annotations

import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from bench.store.results import load
from bench.studies.plot import FIGURES, PROTOCOLS, plot_all
from bench.studies.report import claims
from tests.conftest import ROOT

SHIPPED = ROOT / "results" / "paper"
TABLES = ["runs.csv", "sample.csv", "trajectories.csv"]


@pytest.mark.slow
def test_figures_regenerate_from_the_shipped_csvs(tmp_path: Path) -> None:
    for name in TABLES:
        shutil.copy(SHIPPED / name, tmp_path / name)
    paths = plot_all(tmp_path)
    # Every figure (the paper protocol's under the plain names, the other protocols' with a suffix).
    expected = {f"{fig}{suffix}.{ext}" for fig in FIGURES for ext in ("png", "pdf")
                for suffix in ("", *(p.suffix for p in PROTOCOLS if p.suffix)) if (SHIPPED / f"{fig}{suffix}.{ext}").exists()}
    assert {f"{fig}.{ext}" for fig in FIGURES for ext in ("png", "pdf")} <= expected
    assert {p.name for p in paths} == expected
    for p in paths:
        assert p.stat().st_size > 1000, p
        # Byte for byte the shipped file: no date or version stamp in PNG or PDF.
        assert p.read_bytes() == (SHIPPED / p.name).read_bytes(), f"{p.name} differs"


@pytest.mark.slow
def test_a_part_of_the_reproduction_draws_its_own_figures(tmp_path: Path) -> None:
    """``--only`` a part (here Figs. 1 and 2 under Adam): the figures of its rows, and no
    Fig. 7, whose exact constants are the Fig. 2 networks' (fig1 has one, fig2 none)."""
    for name in TABLES:
        shutil.copy(SHIPPED / name, tmp_path / name)
    df = load(tmp_path / "runs.csv")
    df[df.experiment.isin(["fig1", "fig2", "fig2_ref"])].to_csv(tmp_path / "runs.csv", index=False)
    names = {p.stem for p in plot_all(tmp_path)}
    assert {"fig_1_sample", "fig_2_training_adam", "fig_5_bound"} <= names
    assert not any(n.startswith("fig_7") for n in names)


def test_a_partial_runs_report_says_which_claims_were_not_run(tmp_path: Path) -> None:
    """A table of Fig. 1 alone (``--only fig1``): the report says no claim of Figs. 2 and 3 was
    run, without empty tables or an empty count."""
    from bench.studies.report import report_body

    df = load(SHIPPED / "runs.csv")
    body = "\n".join(report_body(tmp_path, df[df.experiment == "fig1"]))
    assert "None of these claims was run: this table holds the experiments fig1" in body
    assert "reproduced (of those each protocol ran)" not in body and "| claim | the paper | SGD" not in body


@pytest.mark.slow
def test_the_report_regenerates_byte_for_byte_from_the_shipped_tables(tmp_path: Path) -> None:
    from bench.studies.report import write_report
    from bench.studies.study import read_timings

    for name in ("runs.csv", "timings.csv", "sample.csv", "divergence.csv"):  # sample.csv: lip_T's growth with m
        shutil.copy(SHIPPED / name, tmp_path / name)
    path = write_report(tmp_path, load(tmp_path / "runs.csv"), read_timings(tmp_path))
    assert path.read_bytes() == (SHIPPED / "REPORT.md").read_bytes()


@pytest.mark.slow
def test_shipped_table_and_report_agree() -> None:
    df = load(SHIPPED / "runs.csv")
    assert {"train.lr", "data.m", "kkl.A", "system.params.rho", "method.q", "rmse_x1"} <= set(df.columns)
    assert set(df.experiment) >= {"fig1", "fig2", "fig2_sgd", "fig2_sgd1", "fig2_ref", "fig3", "fig3_sgd",
                                  "fig3_ref", "fig4", "fig2_nz7"}
    fig2 = df[df.experiment == "fig2"]
    assert fig2.seed.nunique() >= 5 and fig2.gamma.nunique() == 7
    rows = claims(df)
    assert len(rows) >= 10
    report = (SHIPPED / "REPORT.md").read_text()
    for claim, _, measured, verdict in rows:
        assert f"| {claim} | " in report and f"| {measured} | {verdict} |" in report


@pytest.mark.slow
@pytest.mark.parametrize("launcher", ["submitit_local", "local_parallel"])
def test_cluster_launcher_runs_a_sweep(tmp_path: Path, launcher: str) -> None:
    res = tmp_path / "res"
    cmd = [sys.executable, "-m", "bench.run", "-m", "+experiment=smoke", f"hydra/launcher={launcher}",
           f"results_dir={res}", f"hydra.sweep.dir={tmp_path / 'sweep'}"]
    out = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True, timeout=600)
    assert out.returncode == 0, out.stderr[-2000:]
    df = load(res)
    assert len(df) == 4 and set(df.status) == {"ok"} and df.run_id.is_unique


@pytest.mark.slow
@pytest.mark.parametrize("args", [["gamma=-1", "--only", "fig1"], ["--only", "fig9"]])
def test_paper_stops_at_a_bad_input(tmp_path: Path, args: list[str]) -> None:
    """A bad override or experiment: a one-line error, exit code 2, no row and no report."""
    out = subprocess.run([sys.executable, "-m", "bench.paper", "--work-dir", str(tmp_path / "work"),
                          "--results-dir", str(tmp_path / "res"), *args], cwd=ROOT,
                         capture_output=True, text=True, timeout=120)
    assert out.returncode == 2, out.stderr
    errors = [line for line in out.stderr.splitlines() if "error:" in line]
    assert len(errors) == 1 and ("gamma" in errors[0] or "fig9" in errors[0]), out.stderr
    assert not (tmp_path / "work" / "runs.csv").exists()
    assert not (tmp_path / "res").exists()


def test_shipped_filters_are_flagged_by_the_rule_every_observer_shares() -> None:
    """Every row has the flag (networks too); a filter worse than the constant predictor is not
    flagged for that alone (the test truth is no part of the rule); the REPORT counts the flags."""
    df = load(SHIPPED / "runs.csv")
    assert df[df.status == "ok"].diverged.notna().all()
    filters = df[(df.experiment == "fig3_ref") & df.method.isin(["ekf", "ukf"])]
    assert set(filters.method) == {"ekf", "ukf"} and filters.test_noise.nunique() == 5
    diverged = filters.diverged.fillna(False).astype(bool)
    assert ((filters.test_mse > filters.trivial_rmse ** 2) & ~diverged).any()
    report = (SHIPPED / "REPORT.md").read_text()
    assert f"{int(diverged.sum())} of {len(filters)} filter runs diverged" in report


def test_the_best_gamma_rule_says_reproduced_undecided_or_not() -> None:
    import pandas as pd

    from bench.studies.report import best_gamma_verdict

    rows = []
    for seed in range(5):
        wobble = 0.01 * (seed - 2)
        for gamma, loss in ((1.0, 2.0), (10.0, 1.0), (100.0, 1.0 + 0.002 * (-1) ** seed), (1000.0, 1.5)):
            rows.append({"seed": seed, "gamma": gamma, "val_mse": loss + wobble})
    d = pd.DataFrame(rows)
    near, verdict = best_gamma_verdict(d, 100.0)
    assert set(near) == {10.0, 100.0} and verdict == "reproduced"  # within one standard error
    assert best_gamma_verdict(d, 1000.0)[1] == "not reproduced"  # worse on every seed
    noisy = d.copy()
    noisy.loc[noisy.gamma == 1000.0, "val_mse"] = [1.0 + 0.01 * (s - 2) + v for s, v in enumerate((0.9, -0.3, 0.8, -0.2, 0.4))]
    assert best_gamma_verdict(noisy, 1000.0)[1] == "undecided"  # above the best, but not clearly


def test_shipped_certificates_bracket_and_bound() -> None:
    """Every shipped wm row, under every protocol and sigma, has lip_sdp <= gamma (the SDP's own
    value, to the verification margin); every row with lip_exact has lip_lower <= lip_exact <=
    lip_sdp; the Fig. 2 networks of the paper's protocol (batch 64 and 1) have lip_exact."""
    df = load(SHIPPED / "runs.csv")
    ok = df[df.status == "ok"]
    wm = ok[ok.method == "wm"]
    assert len(wm) and (wm.lip_sdp <= wm.gamma * (1 + 1e-6)).all()
    exact = ok[ok.lip_exact.notna()]
    assert (exact.lip_lower <= exact.lip_exact * (1 + 1e-9)).all()
    assert (exact.lip_exact <= exact.lip_sdp * (1 + 1e-9)).all()
    for exp in ("fig2_sgd", "fig2_sgd1"):
        rows = ok[ok.experiment == exp]
        assert len(rows) and rows.lip_exact.notna().all(), exp


def test_a_rerun_that_changes_only_bookkeeping_keeps_the_table(tmp_path: Path) -> None:
    """A rerun that re-executes runs whose failure is cached writes the same rows but for their
    creation time and commit: the study's table (and so its timings) stays as it was."""
    import pandas as pd

    from bench.store.results import header_for
    from bench.studies.study import write_table

    df = pd.DataFrame({"run_id": ["a", "b"], "status": ["ok", "failed:fit"], "test_rmse": [0.5, None],
                       "created": ["2026-01-01", "2026-01-01"], "code_version": ["0.1.0+g1", "0.1.0+g1"]})
    df = df.reindex(columns=header_for(list(df.columns)))  # every column of a table
    path = tmp_path / "runs.csv"
    assert write_table(df, path)
    first = path.read_bytes()
    assert not write_table(df.assign(created=["2026-02-02", "2026-02-02"], code_version="0.1.0+g2"), path)
    assert path.read_bytes() == first
    assert write_table(df.assign(test_rmse=[0.6, None]), path)  # a result changed: written
    assert path.read_bytes() != first


def _shipped_copy(dest: Path) -> bytes:
    dest.mkdir(parents=True)
    for name in (*TABLES, "timings.csv", "REPORT.md"):
        shutil.copy(SHIPPED / name, dest / name)
    return (dest / "runs.csv").read_bytes()


@pytest.mark.parametrize("args", [["train.epochs=1", "data.m=100", "--only", "fig3"],  # changed settings
                                  ["--only", "fig3"]])  # a part of the default run
def test_a_partial_run_does_not_touch_a_studys_table(tmp_path: Path, args: list[str]) -> None:
    """Before any work: exit 2 with one line, nothing ran (no work folder) and the table, its
    report and timings are as they were."""
    from bench.commands.paper import main

    out, work = tmp_path / "results", tmp_path / "work"
    before = _shipped_copy(out)
    report = (out / "REPORT.md").read_bytes()
    assert main(["--results-dir", str(out), "--work-dir", str(work), *args]) == 2
    assert not work.exists()
    assert (out / "runs.csv").read_bytes() == before
    assert (out / "REPORT.md").read_bytes() == report


def test_collecting_fewer_rows_than_the_table_holds_is_refused(tmp_path: Path, capsys) -> None:
    """``--skip-runs`` over a work folder with fewer rows than the table: not written (exit 2,
    one line naming the experiments and counts); with ``--overwrite`` written; ``--skip-runs``
    over an empty work folder: one line, exit 2."""
    from bench.commands.paper import main

    out, work = tmp_path / "results", tmp_path / "work"
    before = _shipped_copy(out)
    work.mkdir()
    df = load(out / "runs.csv")
    df[df.experiment == "fig3"].head(5).to_csv(work / "runs.csv", index=False)
    _record(work, df[df.experiment == "fig3"].head(5))
    assert main(["--results-dir", str(out), "--work-dir", str(work), "--skip-runs"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "fig3:" in err[0] and "--overwrite" in err[0], err
    assert (out / "runs.csv").read_bytes() == before
    assert main(["--results-dir", str(out), "--work-dir", str(tmp_path / "empty"), "--skip-runs"]) == 2
    assert "no results table" in capsys.readouterr().err
    assert (out / "runs.csv").read_bytes() == before


def _record(work: Path, rows, overrides: tuple[str, ...] = ()) -> None:  # noqa: ANN001
    """The record a study's sweep leaves (bench.studies.study.record_sweeps) of ``rows`` as its runs."""
    import json

    from bench.studies.paper import EXPERIMENTS
    from bench.studies.study import record_sweeps

    ids = work / ".run-ids.json"
    ids.write_text(json.dumps({str(i): [[f"+experiment={e}"], rid] for i, (e, rid)
                               in enumerate(zip(rows.experiment, rows.run_id))}))
    record_sweeps(work, list(EXPERIMENTS), list(overrides))


@pytest.mark.slow
def test_collection_takes_only_the_runs_of_the_last_sweep_at_the_study_s_settings(tmp_path: Path, capsys) -> None:
    """A work folder whose last sweep ran with other settings (train.epochs=1) is not collected
    into the study's table by a ``--skip-runs`` without them (one line, exit 2, the table as it
    was); with the same overrides it is (into another folder); rows of runs the last sweep did
    not make (an earlier protocol's, left in the folder) are never collected."""
    import pandas as pd

    from bench.commands.paper import main
    from bench.studies.paper import EXPERIMENTS

    out, work = tmp_path / "results", tmp_path / "work"
    before = _shipped_copy(out)
    work.mkdir()
    df = load(out / "runs.csv")
    ours = df[df.experiment.isin(EXPERIMENTS)]
    ours.to_csv(work / "runs.csv", index=False)
    _record(work, ours, ("train.epochs=1",))
    assert main(["--results-dir", str(out), "--work-dir", str(work), "--skip-runs"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "ran with train.epochs=1, not the study settings" in err[0], err
    assert (out / "runs.csv").read_bytes() == before
    other = tmp_path / "other"
    assert main(["--results-dir", str(other), "--work-dir", str(work), "--skip-runs", "train.epochs=1"]) == 0
    assert len(load(other / "runs.csv")) == len(ours)
    stale = ours.head(3).assign(run_id=["old1", "old2", "old3"])  # an earlier protocol's rows
    pd.concat([ours, stale]).to_csv(work / "runs.csv", index=False)
    _record(work, ours)
    assert main(["--results-dir", str(out), "--work-dir", str(work), "--skip-runs"]) == 0
    assert not set(load(out / "runs.csv").run_id) & {"old1", "old2", "old3"}


def test_an_added_experiment_keeps_the_others_rows(tmp_path: Path) -> None:
    """Collecting one experiment (as ``--only fig2_sgd1`` does) replaces that experiment's rows
    and keeps every other experiment's rows of the table."""
    from bench.studies.study import merge_into

    out = tmp_path / "results"
    _shipped_copy(out)
    old = load(out / "runs.csv")
    new = old[old.experiment == "fig2"].assign(test_rmse=1.0)
    merged = merge_into(out, new, ["fig2"], overwrite=False)
    assert len(merged) == len(old)
    assert (merged[merged.experiment == "fig2"].test_rmse == 1.0).all()
    assert merged[merged.experiment != "fig2"].run_id.tolist() == old[old.experiment != "fig2"].run_id.tolist()


def test_a_study_with_changed_settings_leaves_its_table(tmp_path: Path) -> None:
    """The qube and designs studies: changed settings into a folder holding a table: exit 2
    before any work, the table as it was."""
    from bench.commands.qube import main

    out, work = tmp_path / "results", tmp_path / "work"
    out.mkdir()
    shutil.copy(ROOT / "results" / "qube" / "runs.csv", out / "runs.csv")
    before = (out / "runs.csv").read_bytes()
    assert main(["--results-dir", str(out), "--work-dir", str(work), "train.epochs=1"]) == 2
    assert not work.exists() and (out / "runs.csv").read_bytes() == before


def test_skip_runs_over_a_malformed_table_is_one_line(tmp_path: Path, capsys) -> None:
    from bench.commands.paper import main

    out, work = tmp_path / "results", tmp_path / "work"
    before = _shipped_copy(out)
    work.mkdir()
    (work / "runs.csv").write_text("a,b\n1,2\n")
    assert main(["--results-dir", str(out), "--work-dir", str(work), "--skip-runs"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "not a kkl-bench table" in err[0], err
    assert (out / "runs.csv").read_bytes() == before


def _grid(values: dict[float, float], seeds: int = 5, spread: float = 0.01):  # noqa: ANN202
    import numpy as np
    import pandas as pd

    rng = np.random.default_rng(0)
    return pd.DataFrame([{"gamma": g, "seed": s, "test_mse": v * (1 + spread * rng.standard_normal())}
                         for g, v in values.items() for s in range(seeds)])


def test_the_interior_optimum_rule_checks_both_ends() -> None:
    """Best at the grid's lowest γ: not an interior optimum (the rule must fail); best inside
    with both ends clearly worse: it is; best inside but the lower end as good: it is not."""
    from bench.studies.report import interior_optimum

    assert not interior_optimum(_grid({1: 1.0, 10: 1.5, 100: 2.0, 1000: 3.0}))
    assert not interior_optimum(_grid({1: 3.0, 10: 2.0, 100: 1.5, 1000: 1.0}))
    assert interior_optimum(_grid({1: 3.0, 10: 1.0, 100: 1.5, 1000: 3.0}))
    assert not interior_optimum(_grid({1: 1.001, 10: 1.0, 100: 1.5, 1000: 3.0}, spread=0.05))
