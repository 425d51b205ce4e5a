"""The KKL filter: exact ZOH against an independent fine-step integration, and the checks on (A, B)."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from bench.data.kkl import KKLError, KKLFilter, check_pair, h2_norm

A = -np.diag([8.0, 4.0, 2.0, 1.0])
B = np.ones(4)


def test_zoh_matches_fine_integration() -> None:
    dt = 0.01
    rng = np.random.default_rng(0)
    y = rng.standard_normal(200)
    kkl = KKLFilter.from_config(A + np.diag([0.5, 0.5, 0.5], 1), B, dt)  # a non-diagonal A too
    z = kkl.filter(y)
    # Independent reference: integrate z' = A z + B y_k on each [t_k, t_k+1] with tight RK45.
    ref = np.zeros((len(y), 4))
    for k in range(len(y) - 1):
        sol = solve_ivp(lambda _t, zz, yk=y[k]: kkl.A @ zz + kkl.B * yk, (0, dt), ref[k],
                        rtol=1e-12, atol=1e-13)
        ref[k + 1] = sol.y[:, -1]
    assert np.max(np.abs(z - ref)) < 1e-9
    # Not Euler: the Euler recursion differs from the exact one by O(dt^2) per step.
    euler = np.zeros_like(ref)
    for k in range(len(y) - 1):
        euler[k + 1] = euler[k] + dt * (kkl.A @ euler[k] + kkl.B * y[k])
    assert np.max(np.abs(euler - ref)) > 1e-5


def test_diagonal_fast_path_equals_the_general_recursion() -> None:
    kkl = KKLFilter.from_config(A, B, 0.01)
    Ad, Bd = kkl.discrete
    y = np.random.default_rng(2).standard_normal((2, 300))
    z0 = np.array([0.5, -1.0, 2.0, 0.1])
    ref = np.zeros((2, 300, 4))
    ref[:, 0] = z0
    for k in range(299):
        ref[:, k + 1] = ref[:, k] @ Ad.T + y[:, k, None] * Bd
    np.testing.assert_allclose(kkl.filter(y, z0=z0), ref, rtol=1e-12, atol=1e-14)


def test_filter_batches_and_shapes() -> None:
    kkl = KKLFilter.from_config(A, B, 0.01)
    y = np.random.default_rng(1).standard_normal((3, 50))
    z = kkl.filter(y)
    assert z.shape == (3, 50, 4)
    np.testing.assert_allclose(z[1], kkl.filter(y[1]), atol=1e-14)
    assert np.all(z[:, 0] == 0)


@pytest.mark.parametrize(
    "A_bad, B_bad, match",
    [
        (np.diag([-1.0, 0.5]), np.ones(2), "Hurwitz"),
        (np.diag([-1.0, 0.0]), np.ones(2), "Hurwitz"),
        (-np.eye(2), np.ones(2), "controllable"),
        (np.diag([-1.0, -2.0]), np.array([1.0, 0.0]), "controllable"),
        (-np.eye(3)[:2], np.ones(2), "square"),
        (np.diag([-1.0, -2.0]), np.ones(3), "length"),
    ],
)
def test_bad_pairs_are_rejected(A_bad: np.ndarray, B_bad: np.ndarray, match: str) -> None:
    with pytest.raises(KKLError, match=match):
        check_pair(A_bad, B_bad)


def test_h2_norm_closed_form_for_diagonal_A() -> None:
    lam = np.array([8.0, 4.0, 2.0, 1.0])
    # For A = -diag(lam), B = ones: P_ii = 1 / (2 lam_i), so ||G||_2^2 = sum 1 / (2 lam_i).
    assert h2_norm(-np.diag(lam), np.ones(4)) == pytest.approx(np.sqrt(np.sum(1 / (2 * lam))), rel=1e-12)
    b = np.array([1.0, 2.0, 0.5, 3.0])
    assert h2_norm(-np.diag(lam), b) == pytest.approx(np.sqrt(np.sum(b**2 / (2 * lam))), rel=1e-12)
