"""The simulator's lean hot path (one input check per step, stacked inputs to every stage,
Pinocchio work buffers reused across calls) against an independent formulation: scipy's
``solve_ivp`` (DOP853, tight tolerances) on the public, fully checked
:func:`constrained_dynamics` with per-arm lists and the torques held. RK4's one-step error must
be tiny and shrink as dt^5; semi-implicit Euler's must be its leading term dt^2/2 a. Bad input
raises what :func:`constrained_dynamics` raises, before any work."""

from pathlib import Path

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from coop_pin.dynamics.solve import check_baumgarte, constrained_dynamics
from coop_pin.dynamics.system import load_scenario
from coop_pin.sim.simulator import Simulator

ROBOTS = Path(__file__).resolve().parents[1] / "robots"
DT = 1e-3                 # s
TOL_RK4_Q = 5e-12         # rad: one RK4 step vs solve_ivp, measured 2.4e-13 (all three methods)
TOL_RK4_V = 1e-10         # rad/s: measured 4.6e-12
LOCAL_ORDER = (25.0, 40.0)  # RK4 one-step error ratio when dt doubles: 2^5 (measured 32.0-32.1)
TOL_EULER = 1.3e-7        # rad: |q_euler - q_exact - dt^2/2 a(q, v)| = O(dt^3), measured 6.4e-9
WRENCH = np.array([3.0, -2.0, 5.0, 0.4, 0.1, -0.7])


@pytest.fixture(scope="module")
def system():
    return load_scenario(ROBOTS / "dual_panda_beam.toml")


def state(system, seed=0):
    rng = np.random.default_rng(seed)
    v = [rng.normal(scale=0.3, size=a.nv) for a in system.arms]
    tau = [a.nonlinear_effects(qi, np.zeros(a.nv)) + rng.normal(scale=2.0, size=a.nv)
           for a, qi in zip(system.arms, system.q0)]
    return system.q0, system.project_velocity(system.q0, v), tau


def exact_step(system, q, v, tau, dt, **kw):
    """Stacked ``(q, v)`` after ``dt`` by scipy's DOP853 (rtol 1e-13) through ``constrained_dynamics``."""
    split, n = np.cumsum([a.nv for a in system.arms])[:-1], sum(a.nv for a in system.arms)

    def f(_t, x):
        cd = constrained_dynamics(system, np.split(x[:n], split), np.split(x[n:], split), tau, **kw)
        return np.concatenate([x[n:], np.concatenate(cd.ddq)])

    x = solve_ivp(f, (0.0, dt), np.concatenate([*q, *v]), method="DOP853", rtol=1e-13, atol=1e-14).y[:, -1]
    return x[:n], x[n:]


def one_step(system, integrator, dt, q, v, tau, **kw):
    q1, v1, first = Simulator(system, integrator=integrator, project=False, **kw).step(q, v, tau, dt)
    assert [len(x) for x in q1] == [a.nv for a in system.arms], "per-arm blocks"
    ref = constrained_dynamics(system, q, v, tau, **kw)
    assert np.array_equal(first.wrenches, ref.wrenches), "the reported dynamics are the first stage's"
    return np.concatenate(q1), np.concatenate(v1), np.concatenate(first.ddq)


@pytest.mark.parametrize("method", ["pinocchio", "gauss", "kkt"])
def test_rk4_step_matches_solve_ivp_to_fifth_order(system, method):
    q, v, tau = state(system)
    kw = dict(method=method, baumgarte=(40.0, 400.0), check_regular=False, object_wrench=WRENCH)
    errors = []
    for dt in (DT, 2 * DT):
        xq, xv = exact_step(system, q, v, tau, dt, **kw)
        q1, v1, _ = one_step(system, "rk4", dt, q, v, tau, **kw)
        errors.append((np.abs(q1 - xq).max(), np.abs(v1 - xv).max()))
    (eq, ev), (eq2, ev2) = errors
    assert eq <= TOL_RK4_Q and ev <= TOL_RK4_V, f"{method}: one RK4 step off by {eq:.1e} rad, {ev:.1e} rad/s"
    for name, r in (("q", eq2 / eq), ("v", ev2 / ev)):
        assert LOCAL_ORDER[0] < r < LOCAL_ORDER[1], f"{method}: RK4 local error ratio of {name} is {r:.1f}, not 2^5"


@pytest.mark.parametrize("method", ["pinocchio", "gauss", "kkt"])
def test_euler_step_is_the_exact_step_plus_its_leading_error(system, method):
    """q+ = q + dt v + dt^2 a, the exact q(dt) = q + dt v + dt^2/2 a + O(dt^3)."""
    q, v, tau = state(system)
    kw = dict(method=method, baumgarte=(40.0, 400.0), check_regular=False, object_wrench=WRENCH)
    xq, _xv = exact_step(system, q, v, tau, DT, **kw)
    q1, _v1, a1 = one_step(system, "euler", DT, q, v, tau, **kw)
    rest = np.abs(q1 - xq - DT**2 / 2 * a1).max()
    assert rest <= TOL_EULER, f"{method}: Euler's q error minus dt^2/2 a is {rest:.1e} rad, not O(dt^3)"


def test_pinocchio_work_buffers_leave_no_trace(system):
    """A call with an object wrench, then one without: the second equals a fresh model's answer
    (the buffers' object torque is reset), and the first call's record is not changed by it."""
    q, v, tau = state(system, seed=1)
    kw = dict(method="pinocchio", check_regular=False)
    pushed = constrained_dynamics(system, q, v, tau, object_wrench=WRENCH, **kw)
    kept = {k: np.copy(getattr(pushed, k)) for k in ("object_acceleration", "wrenches", "object_wrench")}
    kept_ddq = [x.copy() for x in pushed.ddq]
    after = constrained_dynamics(system, q, v, tau, **kw)
    fresh = constrained_dynamics(load_scenario(ROBOTS / "dual_panda_beam.toml"), q, v, tau, **kw)
    for k in ("object_acceleration", "wrenches", "object_wrench", "ee_accelerations"):
        assert np.array_equal(getattr(after, k), getattr(fresh, k)), f"{k} depends on the previous call"
    for k, x in kept.items():
        assert np.array_equal(getattr(pushed, k), x), f"{k} of an earlier result was overwritten"
    assert all(np.array_equal(a, b) for a, b in zip(pushed.ddq, kept_ddq)), "ddq of an earlier result overwritten"
    assert np.abs(pushed.object_acceleration - after.object_acceleration).max() > 1e-3, "the wrench acts"


def raised(call):
    """The exception ``call()`` raises (None if it returns)."""
    try:
        call()
    except Exception as e:  # noqa: BLE001 - compared below
        return e
    return None


def same_error(a, b) -> bool:
    return type(a) is type(b) and str(a) == str(b)


@pytest.mark.parametrize("method", ["pinocchio", "gauss"])
def test_step_rejects_bad_input_like_constrained_dynamics(system, method):
    z = [np.zeros(7)] * 2
    sim = Simulator(system, method=method, integrator="euler", check_regular=False)
    cases = [(system.q0, z[:1], z), (system.q0, [z[0], np.zeros(6)], z),
             (system.q0, [np.zeros(7), np.array([0, 0, np.nan, 0, 0, 0, 0])], z),
             (system.q0, z, [z[0], np.full(7, np.inf)])]
    for q, v, tau in cases:
        expected = raised(lambda q=q, v=v, tau=tau: constrained_dynamics(system, q, v, tau, method=method,
                                                                          check_regular=False))
        assert isinstance(expected, ValueError), "constrained_dynamics refuses the case"
        got = raised(lambda q=q, v=v, tau=tau: sim.step(q, v, tau, 1e-3))
        assert same_error(got, expected), f"step raised {got!r}, constrained_dynamics {expected!r}"
        assert sim.t == 0.0, "the clock must not advance on bad input"


def test_bad_gains_and_wrench_values_are_rejected(system):
    expected = raised(lambda: check_baumgarte((-1.0, 2.0)))
    assert isinstance(expected, ValueError)
    assert same_error(raised(lambda: Simulator(system, baumgarte=(-1.0, 2.0))), expected), "checked at construction"
    z = [np.zeros(7)] * 2
    sim = Simulator(system, method="pinocchio", object_wrench=lambda t: np.zeros(3))
    expected = raised(lambda: constrained_dynamics(system, system.q0, z, z, object_wrench=np.zeros(3)))
    assert isinstance(expected, ValueError)
    got = raised(lambda: sim.step(system.q0, z, z, 1e-3))
    assert same_error(got, expected), "a callable's value is checked every step"
