"""Grey-box identification of Section 3.4.1 on the task-space model: (3.53), (3.56) and the
decoupled (3.83) against the nominal values (3.54), (3.57), (3.59); within 5 % without noise."""

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from coop_pin.analysis import apparent_dynamics
from coop_pin.analysis.identification import (
    fit_coupled_impedance,
    fit_object_impedance,
    fit_second_order,
    push_disturbance,
)
from coop_pin.analysis.task_space_model import experiment_3_4_1, simulate_task_space
from coop_pin.model.errors import InputError
from test_analysis_stability import asymmetric_model

DT = 0.004           # s; the experiment sampled at 1 ms, the fit is exact for any ZOH step
NOMINAL_TOL = 0.05   # issue 5: within 5 % without noise
F_NOISE, T_NOISE = 0.3, 0.02     # F/T sensor noise, N and N m (1 sigma)
P_NOISE, R_NOISE = 2e-4, 1e-3    # motion capture noise, m and rad (1 sigma)


def _record(axes, duration, seed):
    model = experiment_3_4_1()
    W = push_disturbance(duration, DT, 15.0, 2.0, seed=seed, axes=axes)
    traj = simulate_task_space(model, model.wMo_eq, np.zeros(6), lambda t: W[int(round(t / DT))], DT, duration)
    return traj.t, traj.wrench, traj.error


@pytest.fixture(scope="module")
def nominal():
    m = experiment_3_4_1()
    return apparent_dynamics(m.o_r, m.m, m.J, m.d, m.delta, m.k, m.kappa, m.m_o, m.o_J_o)


@pytest.fixture(scope="module")
def push_x():
    return _record([0], 4.0, seed=10)


@pytest.fixture(scope="module")
def push_all():
    return _record(range(6), 5.0, seed=11)


def _noisy(w, e, seed):
    rng = np.random.default_rng(seed)
    return (w + rng.normal(size=w.shape) * np.array([F_NOISE] * 3 + [T_NOISE] * 3),
            e + rng.normal(size=e.shape) * np.array([P_NOISE] * 3 + [R_NOISE] * 3))


def _rel(a, b):
    return np.abs(np.asarray(a) / np.asarray(b) - 1.0)


def test_fit_recovers_an_independently_simulated_system():
    """Data from solve_ivp (not the fit's ZOH discretization) of 2 y_dd + 30 y_d + 400 y = u."""
    t = np.arange(0, 3.0, 0.002)
    u = push_disturbance(3.0 - 0.002, 0.002, 10.0, 0.0, seed=3, axes=[0])[:, 0]
    y = np.zeros(len(t))
    state = np.zeros(2)
    for k in range(len(t) - 1):
        sol = solve_ivp(lambda _, x, uk=u[k]: [x[1], (uk - 30 * x[1] - 400 * x[0]) / 2], (t[k], t[k + 1]), state,
                        rtol=1e-11, atol=1e-14)
        state = sol.y[:, -1]
        y[k + 1] = state[0]
    fit = fit_second_order(t, u, y)
    assert _rel([fit.mass, fit.damping, fit.stiffness], [2.0, 30.0, 400.0]).max() < 1e-5


def test_translation_3_53_matches_3_54(push_x, nominal):
    t, w, e = push_x
    fit = fit_second_order(t, w[:, 0], e[:, 0])
    expected = [nominal.M[0, 0], nominal.D[0, 0], nominal.K[0, 0]]
    assert np.allclose(expected, [21.75, 360.0, 600.0])
    assert _rel([fit.mass, fit.damping, fit.stiffness], expected).max() < NOMINAL_TOL
    wn, en = _noisy(w, e, seed=1)
    noisy = fit_second_order(t, wn[:, 0], en[:, 0])
    assert _rel([noisy.mass, noisy.damping, noisy.stiffness], expected).max() < 0.15, noisy


def test_se3_3_83_matches_3_59(push_all, nominal):
    t, w, e = push_all
    fit = fit_object_impedance(t, w, e)
    z = fit.rotation[2]  # (3.56) about the object's z-axis against (3.57)
    assert np.allclose([nominal.M[5, 5], nominal.D[5, 5], nominal.K[5, 5]], [4.255, 77.6, 196.0])
    assert _rel([z.mass, z.damping, z.stiffness], [4.255, 77.6, 196.0]).max() < NOMINAL_TOL
    for name in ("M", "D", "K"):
        got, want = np.diag(getattr(fit.dynamics, name)), np.diag(getattr(nominal, name))
        assert _rel(got, want).max() < NOMINAL_TOL, f"{name}: {got} vs {want}"
    wn, en = _noisy(w, e, seed=2)
    noisy = fit_object_impedance(t, wn, en)
    for name in ("M", "D", "K"):
        got, want = np.diag(getattr(noisy.dynamics, name)), np.diag(getattr(nominal, name))
        assert _rel(got, want).max() < 0.25, f"{name} with noise: {got} vs {want}"


def test_coupled_fit_on_an_asymmetric_grasp():
    """Three heterogeneous EEs, asymmetric grasp: (3.83) is coupled. The equation-error fit of
    symmetric M, D, K recovers Theorem 5's matrices; the (3.59) structure cannot."""
    model = asymmetric_model()
    W = push_disturbance(4.0, DT, 15.0, 2.0, seed=4)
    traj = simulate_task_space(model, model.wMo_eq, np.zeros(6), lambda t: W[int(round(t / DT))], DT, 4.0)
    lin = model.linearization()
    coupled = fit_coupled_impedance(traj.t, traj.wrench, traj.error)
    decoupled = fit_object_impedance(traj.t, traj.wrench, traj.error).dynamics
    for name in ("M", "D", "K"):
        ref = np.linalg.norm(getattr(lin, name))
        assert np.linalg.norm(getattr(coupled, name) - getattr(lin, name)) < 0.02 * ref, name
        assert np.linalg.norm(getattr(decoupled, name) - getattr(lin, name)) > 0.05 * ref, name


def test_bad_input_is_named():
    t = np.array([0.0, 0.1, 0.2, 0.4] + [0.5 + 0.1 * i for i in range(10)])
    with pytest.raises(InputError) as err:
        fit_second_order(t, np.zeros(len(t)), np.zeros(len(t)))
    assert err.value.name == "t" and np.array_equal(err.value.value, t), "non-uniform steps"
    with pytest.raises(InputError) as err:
        fit_second_order(np.arange(5.0), np.zeros(5), np.zeros(5))
    assert err.value.name == "t" and len(err.value.value) == 5, "too short a record"
    with pytest.raises(InputError) as err:
        fit_second_order(np.arange(20.0), np.zeros(20), np.zeros(5))
    assert err.value.name == "y" and err.value.value.shape == (5,)
    with pytest.raises(InputError) as err:
        fit_object_impedance(np.arange(20.0), np.zeros((20, 3)), np.zeros((20, 6)))
    assert err.value.name == "wrench" and err.value.value.shape == (20, 3)
