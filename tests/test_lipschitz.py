"""Certificates: soundness against exact enumeration, scaling, depth, the fallback chain, the CLI."""

from __future__ import annotations

import itertools
import subprocess
import sys

import numpy as np
import pytest

from bench.certificates.bound import delta_term, generalization_bound, immersion_lipschitz
from bench.certificates.lipsdp import (
    barrier_multipliers,
    certify,
    exact_rho,
    lipsdp_upper_bound,
    lower_bound,
    product_multipliers,
    product_of_norms,
    verified_sqrt_rho,
)
from bench.training.relu_net import numpy_forward, save_weights
from tests.conftest import ROOT


def random_net(widths: list[int], seed: int) -> list[tuple[np.ndarray, np.ndarray]]:
    rng = np.random.default_rng(seed)
    return [(rng.standard_normal((o, i)) / np.sqrt(i), rng.standard_normal(o) * 0.3)
            for i, o in zip(widths[:-1], widths[1:])]


def max_over_activation_patterns(weights) -> float:
    """max ||W_L D_L ... D_1 W_0|| over all 0/1 patterns: >= the exact Lipschitz constant (the
    realizable regions are a subset), and <= LipSDP-Neuron (each D is a slope in [0, 1])."""
    hidden = [W.shape[0] for W, _ in weights[:-1]]
    best = 0.0
    for bits in itertools.product([0.0, 1.0], repeat=sum(hidden)):
        J = weights[0][0]
        pos = 0
        for (W, _), w in zip(weights[1:], hidden):
            J = W @ (np.array(bits[pos:pos + w])[:, None] * J)
            pos += w
        best = max(best, float(np.linalg.norm(J, 2)))
    return best


@pytest.mark.parametrize("widths, seed", [([4, 8, 8, 2], 0), ([4, 8, 8, 2], 1), ([4, 6, 5, 2], 2),
                                          ([4, 8, 2], 3), ([3, 5, 4, 3, 1], 4)])
@pytest.mark.slow
def test_lipsdp_is_sound_and_tighter_than_product(widths: list[int], seed: int) -> None:
    weights = random_net(widths, seed)
    exact_upper = max_over_activation_patterns(weights)
    cert = certify(weights, points=np.random.default_rng(seed).standard_normal((300, widths[0])))
    assert cert.sdp_method in ("sdp", "sdp+repair")
    assert cert.lip_sdp >= exact_upper * (1 - 1e-9)
    assert cert.lip_lower <= exact_upper * (1 + 1e-9)
    assert cert.lip_lower <= cert.lip_sdp <= cert.lip_pon * (1 + 1e-12)
    assert cert.lip_sdp < cert.lip_pon  # LipSDP is tighter than the product on random nets


def test_scaling_a_layer_scales_the_bound() -> None:
    weights = random_net([4, 8, 8, 3], 5)
    base, _, _ = lipsdp_upper_bound(weights)
    for layer, c in [(0, 3.0), (1, 0.25), (2, 10.0)]:
        scaled = [(W * c if i == layer else W, b) for i, (W, b) in enumerate(weights)]
        value, _, _ = lipsdp_upper_bound(scaled)
        assert value == pytest.approx(c * base, rel=1e-6)


def test_one_hidden_layer_and_linear_nets() -> None:
    weights = random_net([4, 8, 3], 6)
    value, how, _ = lipsdp_upper_bound(weights)
    assert how == "sdp" and max_over_activation_patterns(weights) <= value <= product_of_norms(weights)
    linear = random_net([4, 3], 7)
    value, how, _ = lipsdp_upper_bound(linear)
    assert value == pytest.approx(np.linalg.norm(linear[0][0], 2))


def test_barrier_method_matches_the_cvxpy_solution() -> None:
    weights = random_net([4, 8, 8, 3], 8)
    via_cvxpy, how_a, _ = lipsdp_upper_bound(weights)
    via_barrier, how_b, _ = lipsdp_upper_bound(weights, max_cvxpy_neurons=0)
    assert (how_a, how_b) == ("sdp", "barrier")
    assert via_barrier == pytest.approx(via_cvxpy, rel=1e-5)


@pytest.mark.slow
def test_verification_rejects_bad_multipliers_and_chain_survives_a_failing_solver() -> None:
    weights = random_net([4, 8, 8, 3], 9)
    Ws = [W / np.linalg.norm(W, 2) for W, _ in weights]
    zeros = [np.zeros(8), np.zeros(8)]
    assert exact_rho(Ws, zeros) is None and verified_sqrt_rho(Ws, zeros) is None
    assert verified_sqrt_rho(Ws, [-np.ones(8), np.ones(8)]) is None
    # The product multipliers certify (slightly above) the product of norms (1 when normalized).
    assert verified_sqrt_rho(Ws, product_multipliers(Ws)) <= 1.02
    # An unknown solver name: the chain falls back to the barrier method, still sound.
    value, how, status = lipsdp_upper_bound(weights, solver="NOSUCHSOLVER")
    assert how == "barrier" and status.startswith("error")
    assert value >= max_over_activation_patterns(weights) * (1 - 1e-9)
    lams = barrier_multipliers(Ws, product_multipliers(Ws))
    assert all(np.all(lam > 0) for lam in lams)


def test_lower_bound_finds_the_slope_of_a_linear_region() -> None:
    weights = random_net([2, 6, 6, 2], 10)
    lb = lower_bound(weights, np.random.default_rng(0).standard_normal((200, 2)))
    assert 0 < lb <= max_over_activation_patterns(weights) * (1 + 1e-9)


def test_immersion_lipschitz_and_bound_terms() -> None:
    x = np.random.default_rng(0).standard_normal((50, 3))
    T = np.array([[2.0, 0, 0], [0, 1.0, 0], [0, 0, 0.5], [1.0, 1.0, 0]])
    assert immersion_lipschitz(x @ T.T, x) <= np.linalg.norm(T, 2) + 1e-12
    assert immersion_lipschitz(x @ T.T, x) >= 0.8 * np.linalg.norm(T, 2)
    d0 = delta_term(D=5.0, m=1600, h2=0.97, sigma=0.0, dt=0.01, alpha=0.05, eps=0.0)
    assert d0 == pytest.approx(25.0 * np.sqrt(np.log(80.0) / 3200.0))
    d1 = delta_term(D=5.0, m=1600, h2=0.97, sigma=1.0, dt=0.01, alpha=0.05, eps=0.0)
    assert d1 > d0
    assert generalization_bound(0.1, 10.0, 2.0, 5.0, 1600, 0.97, 1.0, 0.01, 0.05, 0.0) == \
        pytest.approx(0.1 + 21.0**2 * d1)


@pytest.mark.slow
def test_cli_prints_the_three_constants_and_rejects_bad_files(tmp_path) -> None:
    weights = random_net([4, 8, 8, 3], 11)
    save_weights(tmp_path / "weights.npz", weights)
    out = subprocess.run([sys.executable, "-m", "bench.lipschitz", str(tmp_path / "weights.npz")],
                         cwd=ROOT, capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    assert "lip_pon=" in out.stdout and "lip_sdp=" in out.stdout and "lip_lower=" in out.stdout
    assert "lip_exact=" in out.stdout
    (tmp_path / "bad.npz").write_text("not a zip")
    np.savez(tmp_path / "partial.npz", W0=np.ones((2, 2)))
    for name in ("missing.npz", "bad.npz", "partial.npz"):
        bad = subprocess.run([sys.executable, "-m", "bench.lipschitz", str(tmp_path / name)],
                             cwd=ROOT, capture_output=True, text=True, timeout=120)
        assert bad.returncode == 2 and len(bad.stderr.strip().splitlines()) == 1
        assert bad.stderr.startswith("error:")


def test_lower_bounds_of_a_stack_equal_each_networks_own() -> None:
    """The stacked ascent gives each network the value it gets alone (its own points, seed and
    step size), and every value is a valid lower bound (at most the product of norms)."""
    from bench.certificates.lipsdp import lower_bounds, product_of_norms

    rng = np.random.default_rng(3)
    nets = [[(rng.standard_normal((8, 4)) * s, rng.standard_normal(8)), (rng.standard_normal((3, 8)), rng.standard_normal(3))]
            for s in (0.1, 1.0, 10.0)]
    pts = [rng.standard_normal((100, 4)) * s for s in (1.0, 5.0, 0.2)]
    together = lower_bounds(nets, pts, [0, 1, 2])
    for k in range(3):
        assert lower_bounds([nets[k]], [pts[k]], [k])[0] == pytest.approx(together[k], rel=1e-12)
        assert together[k] <= product_of_norms(nets[k]) * (1 + 1e-12)


def test_the_corrected_bound_dominates_the_printed_one_term_by_term() -> None:
    """Delta_c >= Delta for any inputs, equal when there is no noise and no transient (both then
    reduce to the Hoeffding term), and the Markov term is (2 / alpha)(1 - alpha / 2) times larger."""
    from bench.certificates.bound import delta_term, delta_term_corrected

    rng = np.random.default_rng(0)
    for _ in range(200):
        D, h2, sigma, eps = rng.uniform(0.1, 10), rng.uniform(0.1, 5), rng.uniform(0, 10), rng.uniform(0, 1)
        alpha, m = rng.uniform(0.01, 0.5), int(rng.integers(10, 10_000))
        assert delta_term_corrected(D, m, h2, sigma, 0.01, alpha, eps) >= delta_term(D, m, h2, sigma, 0.01, alpha, eps)
    assert delta_term_corrected(3.0, 2000, 1.0, 0.0, 0.01, 0.05, 0.0) == delta_term(3.0, 2000, 1.0, 0.0, 0.01, 0.05, 0.0)
    h2, s = 2.0, 1.0  # D = eps = 0 leaves the Markov term alone (dt = 1: s = sigma)
    ratio = delta_term_corrected(0.0, 10**12, h2, s, 1.0, 0.05, 0.0) / delta_term(0.0, 10**12, h2, s, 1.0, 0.05, 0.0)
    assert ratio == pytest.approx((2 / 0.05) * (1 - 0.025), rel=1e-6)


def test_rebalancing_keeps_the_function_exactly_and_balances_the_neurons() -> None:
    """A network whose neurons are rescaled by e^(+-20) (incoming times t, outgoing over t: the same
    function, as a WM network's Psi = e^s does) is certified as tightly as the plain one."""
    from bench.certificates.lipsdp import rebalance

    rng = np.random.default_rng(5)
    plain = [(rng.standard_normal((8, 4)), rng.standard_normal(8)), (rng.standard_normal((8, 8)), rng.standard_normal(8)),
             (rng.standard_normal((3, 8)), rng.standard_normal(3))]
    t1, t2 = np.exp(rng.uniform(-20, 20, 8)), np.exp(rng.uniform(-20, 20, 8))
    scaled = [(plain[0][0] * t1[:, None], plain[0][1] * t1), (plain[1][0] * t2[:, None] / t1[None, :], plain[1][1] * t2),
              (plain[2][0] / t2[None, :], plain[2][1])]
    balanced, ts = rebalance(scaled)
    z = rng.standard_normal((200, 4))
    assert np.array_equal(numpy_forward(z, balanced), numpy_forward(z, scaled))  # bit for bit
    for t in ts:
        assert np.all(np.log2(t) == np.round(np.log2(t)))  # powers of two: exact rescaling
    for layer in range(2):
        ratio = np.linalg.norm(balanced[layer + 1][0], axis=0) / np.linalg.norm(balanced[layer][0], axis=1)
        assert np.all((ratio > 0.2) & (ratio < 5.0))
    value, _, _ = lipsdp_upper_bound(scaled)
    reference, _, _ = lipsdp_upper_bound(plain)
    assert value == pytest.approx(reference, rel=1e-4) and value < 1e-6 * product_of_norms(scaled)
    assert lower_bound(scaled, z) <= value


@pytest.mark.slow
def test_badly_scaled_wm_networks_keep_their_certificate_within_gamma(tmp_path) -> None:
    """The paper's protocol at sigma = 10, gamma = 1000 trains wm networks whose sandwich layers
    have |s| of 15-20 (Psi = e^s); their lip_sdp stays within gamma (it reached 4.4e7 and 1.2e5
    without rebalancing)."""
    import subprocess
    import sys

    from bench.store.results import load
    from tests.conftest import ROOT

    res = subprocess.run([sys.executable, "-m", "bench.run", "-m", "hydra/launcher=batched", "train=paper",
                          "noise=10", "gamma=1000", "seed=0,1,2,3,4", "data.n_test=1", "data.t_test=30",
                          f"results_dir={tmp_path}", f"hydra.sweep.dir={tmp_path}/s"],
                         cwd=ROOT, capture_output=True, text=True, timeout=600)
    assert res.returncode == 0, res.stderr[-2000:]
    df = load(tmp_path)
    assert len(df) == 5 and (df.status == "ok").all()
    assert (df.lip_lower <= df.lip_sdp).all() and (df.lip_sdp <= 1000 * (1 + 1e-6)).all(), df.lip_sdp.tolist()
    # The exact constant of each (2 x 8: computed by default) sits inside the bracket.
    assert df.lip_exact.notna().all()
    assert (df.lip_lower <= df.lip_exact * (1 + 1e-9)).all() and (df.lip_exact <= df.lip_sdp * (1 + 1e-9)).all()


def test_the_heldout_bound_covers_the_mean_as_often_as_it_claims() -> None:
    """Hoeffding over n bounded losses: over many draws of five losses in [0, 1] the bound falls
    below the true mean at most alpha of the time, and a bound without its margin (the mean
    alone) does half of the time."""
    from bench.certificates.bound import heldout_bound, loss_range

    rng = np.random.default_rng(0)
    draws = rng.uniform(0.0, 1.0, size=(4000, 5))  # true mean 0.5
    bounds = np.array([heldout_bound(d, 1.0, 0.1) for d in draws])
    assert (bounds < 0.5).mean() <= 0.1 and (draws.mean(1) < 0.5).mean() > 0.4
    assert loss_range(2.0, 0.5, 3.0, 1.0) == 5.5 ** 2  # (D + ||S(0)|| + L Z)^2


@pytest.mark.slow
def test_the_heldout_bound_holds_on_a_small_system_as_often_as_it_claims() -> None:
    """bound_heldout as a run computes it (the range fixed from the training sample, the losses
    truncated at it), for a fixed map on Van der Pol at test noise 0.1: over 100 independent
    draws of 3 test trajectories it lies above the expected truncated loss (estimated on 300
    other trajectories) at least 1 - alpha of the time."""
    from types import SimpleNamespace

    from bench.config.registry import get_system
    from bench.data.datasets import DataConfig, make_dataset
    from bench.data.kkl import KKLFilter
    from bench.pipeline.execute import network_offset, test_bound

    system = get_system("vanderpol")
    kkl = KKLFilter.from_config(system.kkl_A, system.kkl_B, 0.01)
    cfg = DataConfig(t_end=20, burn_in=5, m=400, n_test=300, t_test=10).for_system(system)
    truth, sample = (make_dataset(system, kkl, cfg, 0.1, 0.1, seed) for seed in (0, 1))
    Z = np.hstack([sample.z_train, np.ones((len(sample.z_train), 1))])
    coef = np.linalg.lstsq(Z, sample.x_train, rcond=None)[0]  # a linear map S(z) = W z + b
    W, b = coef[:-1].T, coef[-1]
    observer = SimpleNamespace(weights=[(W, b)])
    lip = float(np.linalg.norm(W, 2))

    def losses(data) -> np.ndarray:
        k, k1 = data.k_burn, data.k_end
        x_hat = kkl.filter(data.y_test, t=data.t_test)[:, k:k1] @ W.T + b
        return np.mean(np.sum((x_hat - data.x_test[:, k:k1]) ** 2, axis=-1), axis=1)

    alpha = 0.1
    spec = SimpleNamespace(alpha=alpha)
    ell = losses(sample)
    expected = float(np.mean(losses(truth)))  # the range never binds here: truncation changes nothing
    D = float(np.linalg.norm(sample.x_train, axis=-1).max())  # (the certificate's lip_D)
    offset = network_offset(observer, sample)
    results = [test_bound(spec, offset, sample, ell[i:i + 3], lip, D) for i in range(0, 300, 3)]
    assert all(truncated == 0 for _, truncated in results)
    covered = np.mean([bound >= expected for bound, _ in results])
    assert covered >= 1 - alpha
    assert np.mean([np.mean(ell[i:i + 3]) >= expected for i in range(0, 300, 3)]) < 0.9  # the margin matters
