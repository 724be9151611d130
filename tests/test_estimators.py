"""Appendix A estimators on synthetic linear regressions with known parameters.

Expected values come from closed forms: the least-squares solution ``theta_tilde(t) =
P(t) P0^-1 theta_tilde(0)`` with ``P(t)^-1 = P0^-1 + int W^T W``, the analytic response of a
mass-damper, and the invariance of the non-excited direction for the gradient law."""

import numpy as np
import pytest

from coop_pin.estimation.estimators import (
    GradientEstimator,
    LeastSquaresEstimator,
    RegressorFilter,
    integrate_estimator,
)
from coop_pin.model.errors import InputError
from coop_pin.sim.integrators import rk4_step

THETA = np.array([1.5, -0.7])
THETA0 = np.zeros(2)


def pe_signal(t):
    """W = [sin t, cos t]: persistently exciting for theta in R^2."""
    W = np.array([[np.sin(t), np.cos(t)]])
    return W, W @ THETA


def non_pe_signal(t):
    """W = [1, 1] (1 + 0.5 sin t): the direction (1, -1) is never excited."""
    W = np.array([[1.0, 1.0]]) * (1 + 0.5 * np.sin(t))
    return W, W @ THETA


def test_gradient_converges_under_pe_with_decreasing_lyapunov():
    est = GradientEstimator(2, 2.0)
    h = integrate_estimator(est, THETA0, pe_signal, 20.0, 1e-2)
    err = np.linalg.norm(h.theta - THETA, axis=1)
    assert err[-1] < 1e-4 * err[0], f"gradient estimate did not converge: {err[-1]:.2e}"
    assert np.all(np.diff(err ** 2) <= 1e-12), "V = |theta_tilde|^2 / 2 must not increase (P = const)"


def test_gradient_without_pe_keeps_unexcited_component():
    h = integrate_estimator(GradientEstimator(2, 5.0), THETA0, non_pe_signal, 20.0, 1e-2)
    d = np.array([1.0, -1.0]) / np.sqrt(2)
    tilde0, tilde = THETA0 - THETA, h.theta[-1] - THETA
    assert abs(d @ tilde - d @ tilde0) < 1e-9, "the never-excited direction must stay untouched"
    assert abs(np.array([1, 1]) @ tilde) < 1e-4, "the excited direction must converge"


def _gram_pe(t):
    s2 = np.sin(t) ** 2 / 2
    return np.array([[t / 2 - np.sin(2 * t) / 4, s2], [s2, t / 2 + np.sin(2 * t) / 4]])


@pytest.mark.parametrize("information", [False, True])
def test_least_squares_matches_closed_form(information):
    p0 = 10.0
    est = LeastSquaresEstimator(2, p0, information=information)
    h = integrate_estimator(est, THETA0, pe_signal, 5.0, 1e-3)
    P = np.linalg.inv(np.eye(2) / p0 + _gram_pe(5.0))
    expected = THETA + P @ (THETA0 - THETA) / p0
    assert np.allclose(h.theta[-1], expected, atol=1e-8), f"{h.theta[-1]} vs closed form {expected}"


def test_covariance_and_information_forms_agree_with_forgetting():
    kw = dict(forgetting=0.5, normalized=True)
    a = integrate_estimator(LeastSquaresEstimator(2, 50.0, **kw), THETA0, pe_signal, 8.0, 1e-3)
    b = integrate_estimator(LeastSquaresEstimator(2, 50.0, information=True, **kw), THETA0, pe_signal, 8.0, 1e-3)
    assert np.abs(a.theta - b.theta).max() < 1e-7, "two realizations of one estimator differ"
    assert np.linalg.norm(a.theta[-1] - THETA) < 1e-2 * np.linalg.norm(THETA0 - THETA)


def test_forgetting_keeps_gain_bounded_without_excitation():
    est = LeastSquaresEstimator(2, 7.0, forgetting=2.0)
    x = est.initial_state(THETA0)
    zero = lambda t, s: est.derivative(s, np.zeros((1, 2)), np.zeros(1))  # noqa: E731
    for k in range(500):
        x = rk4_step(zero, 0.01 * k, x, 0.01)
    assert np.allclose(est.gain(x), 7.0 * np.eye(2)), "P must stay at P0 without data (no wind-up)"


def test_filtered_derivative_A4_matches_filtering_the_derivative():
    lam, dt = 3.0, 1e-3
    filt = RegressorFilter(lam)
    z, zdot = np.sin, np.cos            # z(t) = sin t
    zf = zdotf = 0.0
    for k in range(3000):
        t = k * dt
        f = lambda tt, s: np.array([filt.derivative(s[0], z(tt)), filt.derivative(s[1], zdot(tt))])  # noqa: E731
        zf, zdotf = rk4_step(f, t, np.array([zf, zdotf]), dt)
    t_end = 3000 * dt
    assert abs(filt.filtered_derivative(z(t_end), z(0.0), zf, t_end) - zdotf) < 1e-9, "(A.4) partial integration"


def test_filtered_regression_identifies_mass_damper_without_acceleration():
    """m xdd + b xd = u with u = sin 2t + cos t; identify (m, b) from u and xd only, (A.3)-(A.5)."""
    m_true, b_true, lam, dt = 2.0, 0.8, 5.0, 1e-3
    u = lambda t: np.sin(2 * t) + np.cos(0.7 * t)  # noqa: E731
    filt = RegressorFilter(lam)
    est = LeastSquaresEstimator(2, 1e6, information=True)

    def f(t, s):   # s = [xd, xd_f, u_f, estimator state]
        xd, xd_f, u_f = s[:3]
        W = np.array([[filt.filtered_derivative(xd, 0.0, xd_f, t), xd_f]])   # [w*xdd, w*xd]
        return np.concatenate([[(u(t) - b_true * xd) / m_true, filt.derivative(xd_f, xd),
                                filt.derivative(u_f, u(t))], est.derivative(s[3:], W, np.array([u_f]))])

    s = np.concatenate([np.zeros(3), est.initial_state([1.0, 0.0])])
    for k in range(20000):
        s = rk4_step(f, k * dt, s, dt)
    assert np.allclose(est.parameters(s[3:]), [m_true, b_true], atol=1e-3), est.parameters(s[3:])


@pytest.mark.parametrize("gain", [0.0, -1.0, [[1.0, 2.0], [2.0, 1.0]], np.eye(3)])
def test_bad_gain_named(gain):
    with pytest.raises(InputError) as err:
        GradientEstimator(2, gain)
    assert err.value.name == "gain" and err.value.value is gain and "(2, 2)" in err.value.expected


@pytest.mark.parametrize("make, name, value", [
    (lambda: GradientEstimator(0, 1.0), "n_params", 0),
    (lambda: GradientEstimator(2.0, 1.0), "n_params", 2.0),
    (lambda: LeastSquaresEstimator(2, 1.0, forgetting=-0.1), "forgetting", -0.1),
    (lambda: LeastSquaresEstimator(2, [[1.0, 0.0], [0.0, -1.0]]), "p0", [[1.0, 0.0], [0.0, -1.0]]),
    (lambda: RegressorFilter(0.0), "bandwidth", 0.0),
    (lambda: integrate_estimator(GradientEstimator(2, 1.0), THETA0, pe_signal, 1.0, 0.0), "dt", 0.0),
    (lambda: integrate_estimator(GradientEstimator(2, 1.0), THETA0, pe_signal, 0.01, 0.1), "duration", 0.01),
])
def test_bad_arguments_named(make, name, value):
    with pytest.raises(InputError) as err:
        make()
    assert (err.value.name, err.value.value) == (name, value)
