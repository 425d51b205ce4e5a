"""``method=kernel`` (methods/kernel.py): the certified Lipschitz constant is never below a
sampled lower bound, on random kernel maps and on trained ones; a linear inverse map is
recovered; the method runs through ``bench.run``."""

from __future__ import annotations

import numpy as np
import pytest

from bench.store.results import load
from methods.kernel import KERNELS, KernelMap, kernel_matrix, select_kernel_map


def _sampled_lower_bound(fmap: KernelMap, rng: np.random.Generator, n: int = 400) -> float:
    """max over sampled points of the Jacobian's norm, and over pairs of the difference quotient."""
    z = fmap.z_shift + fmap.z_scale * (fmap.centers[rng.integers(len(fmap.centers), size=n)]
                                        + 0.3 * rng.standard_normal((n, fmap.centers.shape[1])))
    grad = float(np.max(fmap.jacobian_norms(z)))
    a, b = z[: n // 2], z[n // 2:] + 1e-3 * rng.standard_normal((n - n // 2, z.shape[1]))
    quotient = np.linalg.norm(fmap(a) - fmap(b), axis=1) / np.linalg.norm(a - b, axis=1)
    return max(grad, float(np.max(quotient)))


@pytest.mark.parametrize("kernel", KERNELS)
@pytest.mark.parametrize("seed", range(4))
def test_the_certificate_bounds_random_kernel_maps(kernel: str, seed: int) -> None:
    rng = np.random.default_rng(seed)
    M, n_z, n = 12, 3, 2
    fmap = KernelMap(kernel, float(rng.uniform(0.3, 2.0)), 0.0, rng.standard_normal((M, n_z)),
                     rng.standard_normal((M, n)), np.zeros(n), rng.standard_normal(n_z), rng.uniform(0.5, 2.0, n_z))
    lower = _sampled_lower_bound(fmap, rng)
    assert fmap.lipschitz() >= lower > 0


@pytest.mark.parametrize("kernel", KERNELS)
def test_a_linear_inverse_map_is_recovered_and_the_trained_map_is_certified(kernel: str) -> None:
    rng = np.random.default_rng(0)
    T = np.array([[1.0, 0.5], [-0.3, 2.0], [0.7, -1.1], [0.2, 0.4]])  # z = T x: injective, linear
    x = rng.uniform(-1, 1, (600, 2))
    xv = rng.uniform(-1, 1, (200, 2))
    fmap, train, val = select_kernel_map(x @ T.T, x, xv @ T.T, xv, kernel, 200, 0,
                                         [0.3, 1.0, 3.0], [1e-10, 1e-8, 1e-6])
    xt = rng.uniform(-0.9, 0.9, (200, 2))
    assert np.sqrt(np.mean(np.sum((fmap(xt @ T.T) - xt) ** 2, axis=1))) < 1e-2 * np.sqrt(2 / 3)
    true_lip = 1.0 / np.linalg.svd(T, compute_uv=False)[-1]  # the inverse map's constant on T's range
    assert fmap.lipschitz() >= _sampled_lower_bound(fmap, rng) >= 0.5 * true_lip


def test_the_rkhs_norm_is_the_quadratic_form_of_the_coefficients() -> None:
    rng = np.random.default_rng(1)
    c, beta = rng.standard_normal((5, 2)), rng.standard_normal((5, 1))
    fmap = KernelMap("gaussian", 0.7, 0.0, c, beta, np.zeros(1), np.zeros(2), np.ones(2))
    K = kernel_matrix("gaussian", 0.7, c, c)
    assert fmap.rkhs_norm() == pytest.approx(float(np.sqrt(beta[:, 0] @ K @ beta[:, 0])))


def test_the_kernel_method_runs_and_saves_its_map(run_cli, fast_overrides, tmp_path) -> None:
    assert run_cli(*fast_overrides, "method=kernel", "system=vanderpol", "method.n_centers=100") == 0
    row = load(tmp_path / "res").iloc[0]
    assert row.status == "ok" and row.method == "kernel" and row.test_rmse < row.trivial_rmse
    # its certificate is a column, above the sampled lower bound, and Theorem 1's bound uses it
    assert row.lip_rkhs >= row.lip_lower > 0 and np.isfinite(row.bound) and np.isfinite(row.bound_heldout)
    with np.load(f"{row.run_dir}/kernel.npz") as f:
        assert f["centers"].shape == (100, 5)
