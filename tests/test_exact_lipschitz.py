"""lip_exact: the exact Lipschitz constant by linear regions, against closed forms, a brute-force
enumeration through scipy's linprog, dense sampling and the certified bracket."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from bench.certificates.exact import chebyshev, chebyshev_scipy, exact_lipschitz
from bench.certificates.lipsdp import LipschitzConfig, certify, jacobian_norms


def _net(rng: np.random.Generator, sizes: list[int]) -> list[tuple[np.ndarray, np.ndarray]]:
    return [(rng.standard_normal((o, i)), rng.standard_normal(o)) for i, o in zip(sizes[:-1], sizes[1:])]


def brute_force(weights: list[tuple[np.ndarray, np.ndarray]], tol: float = 1e-9) -> float:
    """Every activation pattern of every hidden neuron, each checked by scipy's linprog: the
    largest Jacobian norm over the patterns whose region has an interior."""
    Ws, bs = [W for W, _ in weights], [b for _, b in weights]
    widths = [W.shape[0] for W in Ws[:-1]]
    n = Ws[0].shape[1]
    best = -np.inf
    for bits in itertools.product((0, 1), repeat=sum(widths)):
        P, cp, G, h, off = np.eye(n), np.zeros(n), [], [], 0
        for k, m in enumerate(widths):
            Q, c = Ws[k] @ P, Ws[k] @ cp + bs[k]
            s = np.where(np.array(bits[off: off + m]) > 0, 1.0, -1.0)
            G.append(-s[:, None] * Q)  # s (Q x + c) >= 0
            h.append(s * c)
            d = (s > 0).astype(float)
            P, cp = d[:, None] * Q, d * c
            off += m
        t, _ = chebyshev_scipy(np.vstack(G), np.concatenate(h))
        if t > tol:
            best = max(best, float(np.linalg.norm(Ws[-1] @ P, 2)))
    return best


def test_closed_forms() -> None:
    rng = np.random.default_rng(0)
    A = rng.standard_normal((3, 4))
    # relu(x) - relu(-x) = x, so f = A x: the constant is ||A||_2 (the product of norms is 2||A||).
    identity = [(np.vstack([np.eye(4), -np.eye(4)]), np.zeros(8)), (np.hstack([A, -A]), np.zeros(3))]
    assert exact_lipschitz(identity).value == pytest.approx(np.linalg.norm(A, 2), rel=1e-12)
    # relu(z1) + relu(z2): gradient (1, 1) on the positive quadrant.
    quadrant = [(np.eye(2), np.zeros(2)), (np.ones((1, 2)), np.zeros(1))]
    assert exact_lipschitz(quadrant).value == pytest.approx(np.sqrt(2), rel=1e-12)
    assert exact_lipschitz([(A, np.zeros(3))]).value == pytest.approx(np.linalg.norm(A, 2), rel=1e-12)  # no hidden layer


def test_a_thin_region_far_from_every_sample() -> None:
    """Slope K on [1000, 1000.001] only (zero elsewhere): no sample lands there, the search finds it."""
    K = 1e4
    net = [(np.ones((2, 1)), np.array([-1000.0, -1000.001])), (np.array([[K, -K]]), np.zeros(1))]
    res = exact_lipschitz(net, points=np.random.default_rng(0).standard_normal((500, 1)))
    assert res.value == pytest.approx(K, rel=1e-12)
    assert res.lps > 0


@pytest.mark.parametrize("sizes,seed", [([2, 4, 4, 2], 0), ([3, 5, 3, 1], 1), ([2, 3, 3, 3, 2], 2),
                                        ([4, 8, 3], 3), ([1, 6, 2], 4), ([3, 6, 5, 2], 5)])
@pytest.mark.slow
def test_random_tiny_nets_against_brute_force_and_sampling(sizes: list[int], seed: int) -> None:
    net = _net(np.random.default_rng(seed), sizes)
    res = exact_lipschitz(net)
    assert res.status == "ok"
    assert res.value == pytest.approx(brute_force(net), rel=1e-12)
    # Dense sampling never exceeds it, and a Jacobian somewhere comes close.
    pts = np.random.default_rng(seed).uniform(-20, 20, (200_000, sizes[0]))
    sampled = jacobian_norms(net, pts).max()
    assert sampled <= res.value * (1 + 1e-12)
    assert sampled >= 0.5 * res.value


def test_chebyshev_equals_scipy() -> None:
    rng = np.random.default_rng(5)
    for _ in range(20):
        G = rng.standard_normal((12, 4))
        h = rng.standard_normal(12)
        t1, x1 = chebyshev(G, h)
        t2, x2 = chebyshev_scipy(G, h)
        assert (t1 == -np.inf) == (t2 == -np.inf)
        if np.isfinite(t2):
            assert t1 == pytest.approx(t2, abs=1e-9)


def test_limits_leave_it_empty() -> None:
    rng = np.random.default_rng(6)
    big = _net(rng, [4, 20, 20, 3])
    assert exact_lipschitz(big).status == "too large" and exact_lipschitz(big).value is None
    net = _net(rng, [4, 8, 8, 3])
    late = exact_lipschitz(net, time_limit=1e-9)
    assert late.status == "time limit" and late.value is None


@pytest.mark.slow
def test_inside_the_certified_bracket() -> None:
    rng = np.random.default_rng(7)
    for _ in range(3):
        net = _net(rng, [4, 8, 8, 3])
        cert = certify(net, rng.standard_normal((400, 4)))
        assert cert.exact_status == "ok"
        assert cert.lip_lower <= cert.lip_exact * (1 + 1e-9) and cert.lip_exact <= cert.lip_sdp * (1 + 1e-9)
    off = certify(net, config=LipschitzConfig(exact=False))
    assert off.lip_exact is None and off.exact_status == "off"
