"""``kpca_kkl``: kernel PCA of the KKL states calibrated on a few labels."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np

from bench.data.datasets import DataConfig, make_dataset
from bench.data.kkl import KKLFilter
from bench.store.results import load
from methods.base import BuildContext
from methods.kpca_kkl import KpcaKKLConfig, fit_coordinates
from systems.vanderpol import VanDerPol


def test_the_coordinates_are_kernel_pcas_transform() -> None:
    from sklearn.decomposition import KernelPCA

    z = np.random.default_rng(0).normal(size=(200, 4))
    coords = fit_coordinates(z, 3, 1.0, 150, seed=1)
    kpca = KernelPCA(n_components=3, kernel="rbf", gamma=coords.gamma, eigen_solver="dense").fit(coords.fit)
    ours, theirs = coords(z), kpca.transform((z - coords.z_shift) / coords.z_scale)
    signs = np.sign(np.sum(ours * theirs, axis=0))  # an eigenvector's sign is arbitrary
    np.testing.assert_allclose(ours, theirs * signs, atol=1e-6)


def _fitted(labels: int | None, seed: int = 0):
    system = VanDerPol()
    kkl = KKLFilter.from_config(system.kkl_A, system.kkl_B, 0.01)
    cfg = DataConfig(t_end=40, burn_in=5, m=400, n_test=1, t_test=20, labels=labels).for_system(system)
    data = make_dataset(system, kkl, cfg, 0.0, 0.0, seed)
    method = KpcaKKLConfig()
    obs = method.build(BuildContext(system, kkl, seed, None, 0.0))  # type: ignore[arg-type]
    return obs, obs.fit(data), data


def test_every_label_kept_equals_no_budget() -> None:
    (a, ra, _), (b, rb, _) = _fitted(None), _fitted(320)
    np.testing.assert_allclose(a.calibration.weights, b.calibration.weights, rtol=1e-9, atol=1e-12)
    assert ra.val_mse == np.float64(rb.val_mse) or abs(ra.val_mse - rb.val_mse) <= 1e-9 * abs(ra.val_mse)


def test_a_few_labels_calibrate_the_coordinates_learned_without_them() -> None:
    obs, report, data = _fitted(20)
    x_hat = obs.estimate(data.t_test, data.y_test)
    k = data.k_burn
    rmse = float(np.sqrt(np.mean(np.sum((x_hat[:, k:] - data.x_test[:, k:]) ** 2, axis=-1))))
    spread = float(np.sqrt(np.mean(np.sum((data.x_test[:, k:] - data.x_mean) ** 2, axis=-1))))
    assert report.val_mse < 0.05 * spread ** 2 and rmse < 0.2 * spread


def test_the_method_runs_saves_and_loads(run_cli, fast_overrides, tmp_path) -> None:
    from bench.pipeline.estimate import load_run

    assert run_cli(*fast_overrides, "method=kpca_kkl", "system=vanderpol", "data.labels=30",
                   "method.scales=[1.0]") == 0
    row = load(tmp_path / "res").iloc[0]
    assert row.status == "ok" and row.test_rmse < row.trivial_rmse
    _, observer = load_run(Path(row.run_dir))
    assert observer.coordinates is not None and observer.calibration.kind in ("affine", "ridge")
    assert dataclasses.is_dataclass(observer.coordinates)
