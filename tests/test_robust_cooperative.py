"""Theorem 7: linearized object dynamics (3.83), its ultimate bound, and a cooperative run."""

import numpy as np
import pinocchio as pin
import pytest

from coop_pin.robust import perturbed
from coop_pin.robust.cooperative import (ComplianceHold, disturbance_bounds, hold_linearization, static_disturbance,
                                         static_pose_error, with_arms)
from coop_pin.robust.objectbound import (EXPERIMENT_3_4_1, LinearizedObject, linearized_object, net_disturbance,
                                         object_bound, peak_gains)
from coop_pin.scenario import load_scenario
from coop_pin.simulate import simulate

QUAD = 1e-3  # trapezoidal quadrature of the impulse-response norm


def test_reproduces_the_experiment_matrices_3_59():
    """Section 3.4.1: m_i = 10 kg, J_i = 0.5 I, r = (0, -+0.4, 0), m_o = 1.75 kg, J_ox = 0.055."""
    r = np.array([[0.0, -0.4, 0.0], [0.0, 0.4, 0.0]])
    M_o = np.diag([1.75] * 3 + [0.055, 0.0, 0.055])
    Mi = np.diag([10.0] * 3 + [0.5] * 3)
    lin = linearized_object(r, M_o, [Mi, Mi], EXPERIMENT_3_4_1)
    assert np.allclose(np.diag(lin.M), [21.75] * 3 + [4.255, 1.0, 4.255]), "M* of (3.59)"
    assert np.allclose(np.diag(lin.D), [360] * 3 + [77.6, 20, 77.6]), "D* of (3.59) (78 printed rounded, 77.6 in (3.57))"
    assert np.allclose(np.diag(lin.K), [600] * 3 + [196, 100, 196]), "K* of (3.59)"
    assert np.allclose(lin.K, lin.K.T) and np.allclose(lin.M[:3, 3:], 0), "symmetric grasp: decoupled (Cor. 2)"


def test_peak_gain_of_an_overdamped_oscillator_is_its_compliance():
    """For m x'' + d x' + k x = f with d^2 > 4 m k the impulse response is positive: L1 = 1/k."""
    lin = LinearizedObject(np.eye(6) * 2.0, np.eye(6) * 100.0, np.diag([400.0] * 3 + [50.0] * 3))
    g = peak_gains(lin).gains
    assert g[0, 0] == pytest.approx(1 / 400, rel=QUAD) and g[1, 1] == pytest.approx(1 / 50, rel=QUAD)
    assert g[0, 1] == pytest.approx(0.0, abs=1e-12)
    b = object_bound(lin, force=4.0, torque=1.0)
    assert b.position == pytest.approx(0.01, rel=QUAD) and b.rotation == pytest.approx(0.02, rel=QUAD)
    assert net_disturbance([[0, 0, 2.0]], [3.0], [1.0], 1.0, 0.5) == (4.0, 1.0 + 2.0 * 3.0 + 0.5)


@pytest.fixture(scope="module")
def beam():
    nominal = load_scenario("robots/dual_panda_beam.toml")
    true = [perturbed(a, link_mass_scale=0.05, link_inertia_scale=0.05, seed=10 + i) for i, a in enumerate(nominal.arms)]
    return nominal, with_arms(nominal, true)


def _pose_error(system, traj):
    wMo0 = system.object_pose0
    dp = traj.object_pose[:, :3] - wMo0.translation
    dth = np.array([pin.log3(pin.XYZQUATToSE3(x).rotation @ wMo0.rotation.T) for x in traj.object_pose])
    return dp, dth


def test_exact_models_hold_the_beam_still(beam):
    nominal, _ = beam
    ctrl = ComplianceHold.at_rest(nominal, nominal.arms, EXPERIMENT_3_4_1)
    traj = simulate(nominal, nominal.q0, [np.zeros(7)] * 2, ctrl, duration=0.1, dt=5e-3)
    dp, dth = _pose_error(nominal, traj)
    assert np.abs(dp).max() < 1e-12 and np.abs(dth).max() < 1e-12, "h_tilde = 0 but the object moved"


def test_estimated_models_settle_at_the_predicted_pose_within_the_bound(beam):
    nominal, true = beam
    ctrl = ComplianceHold.at_rest(nominal, nominal.arms, EXPERIMENT_3_4_1)
    traj = simulate(true, true.q0, [np.zeros(7)] * 2, ctrl, duration=2.5, dt=5e-3)
    dp, dth = _pose_error(true, traj)
    lin = hold_linearization(true, EXPERIMENT_3_4_1)
    r = nominal.grasp_vectors(nominal.object_pose0)
    h = static_disturbance(true.arms, nominal.arms, nominal.q0)
    dx = static_pose_error(lin, r, h)
    assert np.linalg.norm(dp[-1] - dx[:3]) < 0.05 * np.linalg.norm(dx[:3]), "not at K^-1 G h_tilde (5%)"
    zero = np.zeros(7)
    phi = [1.1 * np.linalg.norm(e.nonlinear_effects(q, zero) - a.nonlinear_effects(q, zero))  # 10% margin
           for a, e, q in zip(true.arms, nominal.arms, nominal.q0)]
    fb = [disturbance_bounds(a, q, p) for a, q, p in zip(true.arms, nominal.q0, phi)]
    F, T = net_disturbance(r, [f for f, _ in fb], [t for _, t in fb])
    bound = object_bound(lin, F, T)
    assert np.linalg.norm(dp, axis=1).max() <= bound.position, "object position left Theorem 7's bound"
    assert np.linalg.norm(dth, axis=1).max() <= bound.rotation, "object rotation left Theorem 7's bound"
