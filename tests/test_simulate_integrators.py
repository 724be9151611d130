"""The one integrator module against closed-form solutions: the order of each method (error
ratio on step halving), scipy's adaptive path, the Lie-group retraction with and without
dexp^-1 (Runge-Kutta-Munthe-Kaas), and the step checks."""

import numpy as np
import pinocchio as pin
import pytest

from coop_pin.model.errors import InputError
from coop_pin.model.spatial import dexp3_inverse
from coop_pin.sim.integrators import (
    check_dt,
    rk4_step,
    rk4_step_second_order,
    semi_implicit_euler_step,
    solve_ivp_samples,
    solve_ivp_step,
    time_grid,
)

OMEGA, ZETA = 2 * np.pi, 0.1          # damped oscillator q'' = -OMEGA^2 q - 2 ZETA OMEGA q', 1 Hz
STEPS = (0.02, 0.01, 0.005)           # s; errors at T = 1 s
RK4_RATIO = (13.0, 19.0)              # order 4: ratio 16 per halving (measured 16.0-16.4)
EULER_RATIO = (1.7, 2.5)              # order 1: ratio 2 (measured 2.06-2.12)
LIE_RATIO = (3.5, 4.5)                # order 2 (measured 4.00): no dexp^-1 correction
TOL_IVP = 5e-9                        # solve_ivp (rtol 1e-10, atol 1e-12) vs closed form (measured 2.4e-10)


def oscillator_exact(t):
    """Closed-form (q, v) of the damped oscillator from q = 1, v = 0."""
    wd = OMEGA * np.sqrt(1 - ZETA**2)
    decay = np.exp(-ZETA * OMEGA * t)
    return (decay * (np.cos(wd * t) + ZETA * OMEGA / wd * np.sin(wd * t)),
            -OMEGA**2 / wd * decay * np.sin(wd * t))


def accel(q, v):
    return -OMEGA**2 * q - 2 * ZETA * OMEGA * v


def second_order_error(step, dt):
    q, v = np.array([1.0]), np.array([0.0])
    for _ in range(int(round(1.0 / dt))):
        q, v = step(accel, q, v, dt)
    qe, ve = oscillator_exact(1.0)
    return max(abs(q[0] - qe), abs(v[0] - ve))


def ratios(errors):
    return [errors[i] / errors[i + 1] for i in range(len(errors) - 1)]


@pytest.mark.parametrize("step, bounds", [(rk4_step_second_order, RK4_RATIO),
                                          (semi_implicit_euler_step, EULER_RATIO)])
def test_second_order_steps_have_their_order(step, bounds):
    r = ratios([second_order_error(step, dt) for dt in STEPS])
    assert all(bounds[0] < x < bounds[1] for x in r), f"{step.__name__}: error ratios {r} per halving of dt"


def test_rk4_is_fourth_order_on_a_time_varying_ode():
    """x' = cos(t) x, x(0) = 1: x = exp(sin t). The stage times t + dt/2, t + dt matter here."""
    errors = []
    for dt in STEPS:
        x = np.array([1.0])
        for k in range(int(round(1.0 / dt))):
            x = rk4_step(lambda t, y: np.cos(t) * y, k * dt, x, dt)
        errors.append(abs(x[0] - np.exp(np.sin(1.0))))
    r = ratios(errors)
    assert all(RK4_RATIO[0] < x < RK4_RATIO[1] for x in r), f"RK4 error ratios {r}"


def test_given_first_stage_is_used_instead_of_an_evaluation():
    calls = []

    def f(t, x):
        calls.append(t)
        return -x

    x, k1 = np.array([2.0]), np.array([-2.0])
    assert np.array_equal(rk4_step(f, 0.0, x, 0.1, k1=k1), rk4_step(f, 0.0, x, 0.1)), "k1 = f(t, x) given or not"
    assert len(calls) == 3 + 4, f"3 evaluations with k1 given, 4 without; got {len(calls)}"
    wrong = rk4_step(f, 0.0, x, 0.1, k1=np.array([0.0]))
    assert not np.array_equal(wrong, rk4_step(f, 0.0, x, 0.1)), "a given k1 is really used"


def rotate(R, dx):
    return pin.exp3(dx) @ R


def test_retracted_rk4_on_so3_is_exact_for_a_fixed_axis_and_second_order_for_a_turning_one():
    """R' = S(w) R integrated with R <- exp(dx) R at every stage: a constant w is exact; a
    turning axis loses the commutator term of dexp^-1 (Munthe-Kaas), so the order drops to 2."""
    w0 = np.array([0.3, -1.2, 0.8])
    R = np.eye(3)
    for k in range(50):
        R = rk4_step(lambda t, R: w0, 0.02 * k, R, 0.02, retract=rotate)
    assert np.linalg.norm(pin.log3(R.T @ pin.exp3(w0))) < 1e-13, "constant angular velocity"

    def w(t):
        return 2.0 * np.array([np.cos(3 * t), np.sin(3 * t), 0.5])
    exact = solve_ivp_step(lambda t, x: (pin.skew(w(t)) @ x.reshape(3, 3)).ravel(), 0.0, np.eye(3).ravel(), 1.0,
                           "DOP853", 1e-13, 1e-14).reshape(3, 3)
    errors = []
    for dt in STEPS:
        R = np.eye(3)
        for k in range(int(round(1.0 / dt))):
            R = rk4_step(lambda t, R: w(t), k * dt, R, dt, retract=rotate)
        errors.append(np.linalg.norm(pin.log3(R.T @ exact)))
    r = ratios(errors)
    assert all(LIE_RATIO[0] < x < LIE_RATIO[1] for x in r), f"retracted RK4 on SO(3): error ratios {r}"


def turning_axis(t):
    """A world-axes angular velocity whose axis turns, rad/s."""
    return 2.0 * np.array([np.cos(3 * t), np.sin(3 * t), 0.5])


def test_munthe_kaas_rk4_on_so3_is_fourth_order_for_a_turning_axis():
    """The same R' = S(w(t)) R with each stage's w mapped by dexp^-1 at the stage's increment
    (Runge-Kutta-Munthe-Kaas): order 4 again against the DOP853 reference."""
    exact = solve_ivp_step(lambda t, x: (pin.skew(turning_axis(t)) @ x.reshape(3, 3)).ravel(), 0.0,
                           np.eye(3).ravel(), 1.0, "DOP853", 1e-13, 1e-14).reshape(3, 3)
    errors = []
    for dt in STEPS:
        R = np.eye(3)
        for k in range(int(round(1.0 / dt))):
            R = rk4_step(lambda t, R: turning_axis(t), k * dt, R, dt, retract=rotate, dexpinv=dexp3_inverse)
        errors.append(np.linalg.norm(pin.log3(R.T @ exact)))
    r = ratios(errors)
    assert all(RK4_RATIO[0] < x < RK4_RATIO[1] for x in r), f"RKMK4 on SO(3): error ratios {r}"


def test_solve_ivp_paths_match_the_closed_form():
    def f(_t, x):
        return np.array([x[1], accel(x[0], x[1])])

    x1 = solve_ivp_step(f, 0.0, np.array([1.0, 0.0]), 1.0)
    assert np.abs(x1 - oscillator_exact(1.0)).max() < TOL_IVP, "solve_ivp_step"
    t = np.linspace(0.0, 1.0, 11)
    X = solve_ivp_samples(f, np.array([1.0, 0.0]), t)
    assert X.shape == (11, 2) and np.abs(X - np.array(oscillator_exact(t)).T).max() < TOL_IVP, "solve_ivp_samples"


def test_failed_solve_ivp_is_refused():
    """x' = x^2, x(0) = 1 blows up at t = 1."""
    with pytest.raises(RuntimeError, match="solve_ivp"):
        solve_ivp_step(lambda _t, x: x**2, 0.0, np.array([1.0]), 2.0)


def test_time_grid_and_its_checks():
    t = time_grid(0.1, 0.02)
    assert t.shape == (6,) and t[3] == 3 * 0.02
    for dt in (0.0, -1.0, np.nan, np.inf, "fast", None):
        with pytest.raises(InputError) as err:
            check_dt(dt)
        assert err.value.name == "dt" and err.value.value is dt
    for duration in (0.01, np.inf, np.nan, None):
        with pytest.raises(InputError) as err:
            time_grid(duration, 0.02)
        assert err.value.name == "duration" and err.value.value is duration
