"""Theorem 7: linearized object dynamics (3.83), its ultimate bound, and a cooperative run."""

import numpy as np
import pinocchio as pin
import pytest

from coop_pin.analysis import apparent_dynamics, net_disturbance_bound, ultimate_bound
from coop_pin.control.task_run import LoopSettings, pose_errors, run_task
from coop_pin.control.tasks import make_task
from coop_pin.dynamics.system import load_scenario
from coop_pin.experiments.theorem7_bound import hold_dynamics, peak_gains
from coop_pin.experiments.theorem7_hold import (
    ComplianceHold,
    disturbance_bounds,
    hold_linearization,
    static_disturbance,
    static_pose_error,
    with_arms,
)
from coop_pin.model.impedance_params import ImpedanceParams
from coop_pin.model.spatial import skew
from coop_pin.robust import perturbed
from coop_pin.sim.simulator import simulate


def test_peak_gains_match_the_analysis_bound():
    r = np.array([[0.0, -0.4, 0.0], [0.0, 0.4, 0.0]])
    J_o = np.diag([0.055, 0.0, 0.055])
    dyn = apparent_dynamics(r, [10.0] * 2, [0.5 * np.eye(3)] * 2, [180.0] * 2, [10.0] * 2, [300.0] * 2, [50.0] * 2,
                            1.75, J_o)
    ref = ultimate_bound(dyn, 3.0, 2.0)  # analysis default horizon (40 decays)
    assert peak_gains(dyn).bound(3.0, 2.0) == pytest.approx((ref.position, ref.rotation), rel=1e-5)


def test_full_ee_inertias_reduce_to_theorem_5_for_virtual_masses():
    """With M_i = diag(m_i I, J_i), hold_dynamics' M equals apparent_dynamics' (3.36), and the
    experiment of section 3.4.1 gives M* of (3.59)."""
    r = np.array([[0.0, -0.4, 0.0], [0.0, 0.4, 0.0]])
    J_o = np.diag([0.055, 0.0, 0.055])
    Mi = np.diag([10.0] * 3 + [0.5] * 3)
    dyn = hold_dynamics(r, 1.75, J_o, [Mi, Mi], ImpedanceParams())
    ref = apparent_dynamics(r, [10.0, 10.0], [0.5 * np.eye(3)] * 2, [180.0] * 2, [10.0] * 2, [300.0] * 2,
                            [50.0] * 2, 1.75, J_o)
    assert np.allclose(dyn.M, ref.M) and np.allclose(dyn.D, ref.D) and np.allclose(dyn.K, ref.K)
    assert np.allclose(np.diag(dyn.M), [21.75] * 3 + [4.255, 1.0, 4.255]), "M* of (3.59)"
    assert np.allclose(np.diag(dyn.D), [360] * 3 + [77.6, 20, 77.6]), \
        "D* of (3.59) (78 printed rounded, 77.6 in (3.57))"
    rng = np.random.default_rng(0)
    A = rng.normal(size=(6, 6))
    full = A @ A.T + np.eye(6)  # a coupled EE inertia: M = M_o + G_1 full G_1^T
    one = hold_dynamics(r[:1], 1.75, J_o, [full], ImpedanceParams())
    G1 = np.block([[np.eye(3), np.zeros((3, 3))], [skew(r[0]), np.eye(3)]])
    assert np.allclose(one.M, np.diag([1.75] * 3 + [0.055, 0.0, 0.055]) + G1 @ full @ G1.T)


@pytest.fixture(scope="module")
def beam():
    nominal = load_scenario("robots/dual_panda_beam.toml")
    true = [perturbed(a, link_mass_scale=0.05, link_inertia_scale=0.05, seed=10 + i)
            for i, a in enumerate(nominal.arms)]
    return nominal, with_arms(nominal, true)


def _pose_error(system, traj):
    wMo0 = system.object_pose0
    dp = traj.object_pose[:, :3] - wMo0.translation
    dth = np.array([pin.log3(pin.XYZQUATToSE3(x).rotation @ wMo0.rotation.T) for x in traj.object_pose])
    return dp, dth


def test_exact_models_hold_the_beam_still(beam):
    nominal, _ = beam
    ctrl = ComplianceHold.at_rest(nominal, nominal.arms, ImpedanceParams())
    traj = simulate(nominal, nominal.q0, [np.zeros(7)] * 2, ctrl, duration=0.1, dt=5e-3)
    dp, dth = _pose_error(nominal, traj)
    assert np.abs(dp).max() < 1e-12 and np.abs(dth).max() < 1e-12, "h_tilde = 0 but the object moved"


def test_estimated_models_settle_at_the_static_error_of_3_83(beam):
    """The beam held with 5%-wrong link models settles at dx = K^-1 G h_tilde, h_tilde_i =
    J_bar_i^T (Gamma_hat_i - Gamma_i). (Notebook 05 checks it against Theorem 7's bound too;
    that bound needs the stiff (3.83) of M^Lambda_i integrated, ~10 s, so it is not repeated here.)"""
    nominal, true = beam
    ctrl = ComplianceHold.at_rest(nominal, nominal.arms, ImpedanceParams())
    traj = simulate(true, true.q0, [np.zeros(7)] * 2, ctrl, duration=2.5, dt=5e-3)
    dp, dth = _pose_error(true, traj)
    lin = hold_linearization(true, ImpedanceParams())
    r = nominal.grasp_vectors(nominal.object_pose0)
    dx = static_pose_error(lin, r, static_disturbance(true.arms, nominal.arms, nominal.q0))
    assert np.linalg.norm(dp[-1] - dx[:3]) < 0.05 * np.linalg.norm(dx[:3]), "not at K^-1 G h_tilde (5%)"
    assert np.linalg.norm(dth[-1] - dx[3:]) < 0.05 * np.linalg.norm(dx[3:]), "rotation not at K^-1 G h_tilde (5%)"


def test_position_based_impedance_with_estimated_models_stays_within_the_bound(beam):
    """The thesis' controller (coop_pin.control, FL with the nominal models) against Theorem 7
    with Theorem 5's M (virtual masses of 3.4.1) and h_tilde_i = J_bar^T (Gamma_hat - Gamma)."""
    nominal, true = beam
    wMo0 = nominal.object_pose0
    res = run_task(true, make_task("hold", wMo0), 1.0, LoopSettings(), models=list(nominal.arms), record_every=10)
    dp, dth = pose_errors(res)
    r = nominal.grasp_vectors(wMo0)
    zero = np.zeros(7)
    fb = [disturbance_bounds(a, q, 1.1 * np.linalg.norm(e.nonlinear_effects(q, zero) - a.nonlinear_effects(q, zero)))
          for a, e, q in zip(true.arms, nominal.arms, nominal.q0)]
    F, T = net_disturbance_bound(r, [f for f, _ in fb], [t for _, t in fb])
    J_o = wMo0.rotation @ nominal.object.inertia @ wMo0.rotation.T
    dyn = apparent_dynamics(r, [10.0] * 2, [0.5 * np.eye(3)] * 2, [180.0] * 2, [10.0] * 2, [300.0] * 2, [50.0] * 2,
                            nominal.object.mass, J_o)
    bound = ultimate_bound(dyn, F, T)
    assert dp.max() > 1e-6, "the model error had no visible effect"
    assert dp.max() <= bound.position and dth.max() <= bound.rotation, "outside Theorem 7's bound"
