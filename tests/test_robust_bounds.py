"""Sweeps of Lemma 3's terms, sliding gains, and the error term (3.78) against the dynamics."""

import numpy as np
import pinocchio as pin
import pytest

from coop_pin.model.arm import Arm
from coop_pin.model.errors import InputError
from coop_pin.robust import model_error_terms, nominal_estimate, perturbed
from coop_pin.robust.gains import book_gain, eta_check, sliding_gains
from coop_pin.robust.sweep import UncertainSet, sobol_points, sweep_bounds

TOL = 1e-9
COM = (0.0, 0.0, 0.05)


@pytest.fixture(scope="module")
def panda():
    return Arm.from_robot("panda")


@pytest.fixture(scope="module")
def uset(panda):
    return UncertainSet(panda, (0.0, 1.0), COM, link_error=0.05, seed=4)


def test_payload_interpolation_is_exact(panda, uset):
    x = sobol_points(uset.dim, 0, 4, seed=0)
    q, v, m = uset.states(x)
    L, G = uset.true_model(q, v, m)
    for i in range(len(x)):
        direct = perturbed(panda, m[i], COM, 0.05, 0.05, seed=4)  # same seed -> same link factors
        assert np.allclose(L[i], direct.joint_inertia(q[i]), rtol=TOL, atol=1e-12), "Lambda(m) not affine in m"
        assert np.allclose(G[i], direct.nonlinear_effects(q[i], v[i]), rtol=TOL, atol=1e-9), "Gamma(m) not affine"


def test_sweep_suprema_are_attained_and_failures_counted(panda, uset):
    est = nominal_estimate(panda)
    b = sweep_bounds(uset, est, 512, seed=1, chunk=200, n_starts=1, hops=0)
    x = sobol_points(uset.dim, 0, 512, seed=1)
    q, v, m = uset.states(x)
    for name, sup in (("alpha", b.alpha), ("phi", b.phi), ("inv_inertia_norm", b.B_M)):
        assert sup.refined >= sup.sampled and sup.moved >= 0.0, f"refinement lowered {name}"
        true = perturbed(panda, sup.payload, COM, 0.05, 0.05, seed=4)
        at = model_error_terms(true, est, sup.q[None], sup.v[None])
        assert getattr(at, name)[0] == pytest.approx(sup.refined, rel=1e-7), f"{name} sup not attained at its state"
        assert np.all(sup.q >= panda.lower - 1e-12) and np.all(sup.q <= panda.upper + 1e-12), "sup outside limits"
    direct = [model_error_terms(perturbed(panda, mi, COM, 0.05, 0.05, seed=4), est, qi[None], vi[None]).alpha[0]
              for qi, vi, mi in zip(q[:64], v[:64], m[:64])]
    assert b.alpha.sampled >= max(direct) - 1e-12, "sampled sup below a sample"
    expected_fail = np.count_nonzero(uset.terms(est, x).alpha >= 1.0)
    assert b.failures.count == expected_fail and b.failures.fraction == pytest.approx(expected_fail / 512)
    assert np.all(b.failures.alpha >= 1.0)


def test_exact_estimate_has_zero_alpha(panda):
    exact = UncertainSet(panda)
    b = sweep_bounds(exact, nominal_estimate(panda), 64, n_starts=1, hops=0)
    assert b.alpha.refined < 1e-10 and b.phi.refined < 1e-9 and b.assumption_375_holds


def test_bad_payload_range_is_named(panda):
    for bad in ((1.0, 0.5), (-0.1, 1.0), ("a", 1.0), (0.0,), (0.0, np.inf)):
        with pytest.raises(InputError) as err:
            UncertainSet(panda, bad)
        assert err.value.name == "payload_range" and err.value.value == bad


def test_book_gain_formula_and_alpha_guard():
    # (alpha Q_M + alpha ||K|| e + B_M Phi) / (1 - alpha) by hand: (1 + 1.5 + 2) / 0.5
    assert book_gain(0.5, 2.0, 3.0, 1.0, 4.0, 0.5) == pytest.approx(9.0)
    for alpha in (1.0, 1.5, float("nan")):               # (3.75) needs alpha < 1 strictly
        with pytest.raises(InputError) as err:
            book_gain(alpha, 0.0, 0.0, 0.0, 1.0, 1.0)
        assert err.value.name == "alpha" and err.value.value is alpha


def test_eta_is_the_closed_loop_acceleration_error(panda, uset):
    """(3.77)-(3.78): with tau = Lambda_hat mu + Gamma_hat, the true arm's ddq equals mu - eta."""
    x = sobol_points(uset.dim, 0, 3, seed=2)
    q, v, m = uset.states(x)
    est = panda
    rng = np.random.default_rng(0)
    for i in range(3):
        true = perturbed(panda, m[i], COM, 0.05, 0.05, seed=4)
        mu = rng.normal(size=7)
        tau = est.joint_inertia(q[i]) @ mu + est.nonlinear_effects(q[i], v[i])
        ddq = pin.aba(true.model, true.data, q[i], v[i], tau)
        L, Lh = true.joint_inertia(q[i]), est.joint_inertia(q[i])
        dG = est.nonlinear_effects(q[i], v[i]) - true.nonlinear_effects(q[i], v[i])
        eta = (np.eye(7) - np.linalg.solve(L, Lh)) @ mu - np.linalg.solve(L, dG)  # (3.78) as printed
        assert np.allclose(mu - ddq, eta, atol=1e-8), "(3.77) ddq = mu - eta violated"


def test_book_gain_suffices_and_thesis_gain_does_not(panda, uset):
    est = nominal_estimate(panda)
    small = UncertainSet(panda, (0.0, 0.0), COM, link_error=0.05, seed=4)  # alpha < 1 here
    b = sweep_bounds(small, est, 1024, n_starts=2, hops=0)
    assert b.assumption_375_holds, f"expected alpha < 1 for 5% link errors, got {b.alpha.refined}"
    g = sliding_gains(b, Q_M=0.0, Kp=np.eye(7), Kd=np.eye(7), e_max=0.0)  # states e -> 0, xi_dd^d = 0
    x = sobol_points(small.dim, 0, 1024, seed=9)  # other points than the sweep's
    book = eta_check(small, est, x, g.book)
    assert np.all(book.eta_norm <= book.upper + 1e-9), "realized ||eta|| above its bound"
    assert np.all(book.eta_norm <= g.book * (1 + 1e-9)), "book gain: ||eta|| > rho"
    thesis = eta_check(small, est, x, g.thesis)
    assert np.any(thesis.eta_norm > g.thesis), "(3.79) was expected to be insufficient somewhere"
    assert np.any(thesis.drift > g.thesis), "(3.79): expected dV/dt > 0 near e = 0 somewhere"
