"""The simulator's lean hot path (one input check per step, stacked inputs to every stage,
Pinocchio work buffers reused across calls) against a step written on the public, fully
checked :func:`constrained_dynamics` with per-arm lists; and the same clear errors as before
for bad input, raised before any work."""

from pathlib import Path

import numpy as np
import pytest

from coop_pin.dynamics.solve import constrained_dynamics
from coop_pin.dynamics.system import load_scenario
from coop_pin.model.errors import InputError
from coop_pin.sim.simulator import Simulator

ROBOTS = Path(__file__).resolve().parents[1] / "robots"
TOL_STEP = 1e-12          # max |x_fast - x_reference|, rad and rad/s, after one step (round-off only)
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


def reference_step(system, q, v, tau, dt, integrator, **kw):
    """Euler or RK4 on per-arm lists through ``constrained_dynamics`` at every stage."""
    split = np.cumsum([a.nv for a in system.arms])[:-1]

    def acc(xq, xv):
        cd = constrained_dynamics(system, np.split(xq, split), np.split(xv, split), tau, **kw)
        return np.concatenate(cd.ddq)

    xq, xv = np.concatenate(q), np.concatenate(v)
    if integrator == "euler":
        xv = xv + dt * acc(xq, xv)
        return xq + dt * xv, xv
    k1q, k1v = xv, acc(xq, xv)
    k2q = xv + 0.5 * dt * k1v
    k2v = acc(xq + 0.5 * dt * k1q, k2q)
    k3q = xv + 0.5 * dt * k2v
    k3v = acc(xq + 0.5 * dt * k2q, k3q)
    k4q = xv + dt * k3v
    k4v = acc(xq + dt * k3q, k4q)
    return xq + dt / 6 * (k1q + 2 * k2q + 2 * k3q + k4q), xv + dt / 6 * (k1v + 2 * k2v + 2 * k3v + k4v)


@pytest.mark.parametrize("method", ["pinocchio", "gauss", "kkt"])
@pytest.mark.parametrize("integrator", ["euler", "rk4"])
def test_step_equals_reference_step(system, method, integrator):
    q, v, tau = state(system)
    kw = dict(method=method, baumgarte=(40.0, 400.0), check_regular=False, object_wrench=WRENCH)
    sim = Simulator(system, integrator=integrator, project=False, **kw)
    q1, v1, first = sim.step(q, v, tau, 1e-3)
    xq, xv = reference_step(system, q, v, tau, 1e-3, integrator, **kw)
    assert np.abs(np.concatenate(q1) - xq).max() <= TOL_STEP, f"{method}/{integrator}: q after one step"
    assert np.abs(np.concatenate(v1) - xv).max() <= TOL_STEP, f"{method}/{integrator}: v after one step"
    ref = constrained_dynamics(system, q, v, tau, **kw)
    assert np.array_equal(first.wrenches, ref.wrenches), f"{method}: first-stage wrenches"
    assert [len(x) for x in q1] == [a.nv for a in system.arms], "per-arm blocks"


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


@pytest.mark.parametrize("method", ["pinocchio", "gauss"])
def test_step_rejects_bad_input_like_constrained_dynamics(system, method):
    z = [np.zeros(7)] * 2
    sim = Simulator(system, method=method, integrator="euler", check_regular=False)
    bad_v = [np.zeros(7), np.array([0, 0, np.nan, 0, 0, 0, 0])]
    cases = [((system.q0, z[:1], z), "v"),                          # one array per arm
             ((system.q0, [z[0], np.zeros(6)], z), "v[1]"),         # arm 1 has 7 joints
             ((system.q0, bad_v, z), "v[1]"),
             ((system.q0, z, [z[0], np.full(7, np.inf)]), "tau[1]")]
    for args, name in cases:
        with pytest.raises(InputError) as e:
            sim.step(*args, 1e-3)
        assert e.value.name == name
        assert sim.t == 0.0, "the clock must not advance on bad input"


def test_bad_gains_and_wrench_values_are_rejected(system):
    with pytest.raises(InputError) as e:
        Simulator(system, baumgarte=(-1.0, 2.0))
    assert (e.value.name, e.value.value) == ("baumgarte", (-1.0, 2.0)), "checked at construction"
    z = [np.zeros(7)] * 2
    sim = Simulator(system, method="pinocchio", object_wrench=lambda t: np.zeros(3))
    with pytest.raises(InputError) as e:
        sim.step(system.q0, z, z, 1e-3)
    assert e.value.name == "object_wrench" and np.array_equal(e.value.value, np.zeros(3)), \
        "a callable's value is checked every step"
