"""The compliance hold with a per-arm torque-level robust term inside the closed chain (issue 16)."""

import numpy as np
import pinocchio as pin
import pytest
from scipy.linalg import block_diag, expm

from coop_pin.analysis import axis_gains, split_bound
from coop_pin.dynamics.system import load_scenario
from coop_pin.experiments.theorem7_bound import HORIZON_DECAYS, peak_gains
from coop_pin.experiments.theorem7_hold import ComplianceHold, hold_linearization, static_disturbance, with_arms
from coop_pin.experiments.theorem7_robust import (
    RobustHold,
    credited_disturbance,
    credited_linearization,
    credited_terms,
    measured_disturbance,
    rotation_floor,
    run_hold,
    split_corners,
    theorem7_pose_bound,
)
from coop_pin.model.errors import InputError
from coop_pin.model.grasp import grasp_blocks
from coop_pin.model.impedance_params import ImpedanceParams
from coop_pin.robust import nominal_estimate, perturbed
from coop_pin.robust.controllers import RobustTracker

KP, KD = 100.0 * np.eye(7), 20.0 * np.eye(7)
P = block_diag(KP, np.eye(7))
RHO, EPS = 25.0, 0.05  # N m, about the exact requirement at the pose (docs/lemma3.md section 6)
RHO_W = 112.7  # the weighted design's gain of arm 1 (docs/lemma3.md section 6), used for both arms


@pytest.fixture(scope="module")
def beam():
    """Nominal beam, and the true one: links 10 %, an unknown 2 kg 5 cm beyond each EE."""
    nominal = load_scenario("robots/dual_panda_beam.toml")
    true = [perturbed(a, 2.0, (0.0, 0.0, 0.05), 0.1, 0.1, seed=10 + i) for i, a in enumerate(nominal.arms)]
    hold = ComplianceHold.at_rest(nominal, nominal.arms, ImpedanceParams())
    return nominal, with_arms(nominal, true), hold


def _robust(nominal, hold, rho=RHO, eps=EPS, design="torque"):
    trackers = [RobustTracker(nominal_estimate(a), KP, KD, rho, P=P, epsilon=eps, design=design)
                for a in nominal.arms]
    return RobustHold.at_rest(hold, trackers)


def test_robust_torque_is_the_torque_level_term(beam):
    """tau_r = rho' z / eps inside the layer and rho' z / ||z|| outside, z = D^T Q (q0 - q, -v)."""
    nominal, _, hold = beam
    ctrl = _robust(nominal, hold)
    Q = ctrl.trackers[0].Q
    rng = np.random.default_rng(0)
    for scale, inside in ((1e-3, True), (1.0, False)):
        q, v = nominal.q0[0] + scale * rng.normal(size=7), scale * rng.normal(size=7)
        z = Q[7:] @ np.concatenate([nominal.q0[0] - q, -v])
        expected = RHO * z / (EPS if inside else np.linalg.norm(z))
        assert ctrl.in_layer(0, q, v) == inside
        assert np.allclose(ctrl.robust_torque(0, q, v), expected, rtol=1e-9, atol=1e-12)
        taus, base = ctrl(0.0, [q, nominal.q0[1]], [v, np.zeros(7)]), hold(0.0, [q, nominal.q0[1]], [v, np.zeros(7)])
        assert np.allclose(taus[0] - base[0], expected) and np.allclose(taus[1], base[1]), "arm 2 at rest: no term"


def test_one_tracker_per_arm(beam):
    nominal, _, hold = beam
    with pytest.raises(InputError) as err:
        RobustHold(hold, _robust(nominal, hold).trackers[:1], hold.q_rest)
    assert err.value.name == "trackers"


def test_measured_disturbance_at_rest_is_the_static_one(beam):
    """At q0, v = 0 and without a robust term it is (3.81)'s J_bar^T (Gamma_hat - Gamma); a robust
    torque adds J_bar^T tau_r."""
    nominal, true, hold = beam
    ref = static_disturbance(true.arms, nominal.arms, nominal.q0)
    tau_r = np.linspace(-1.0, 1.0, 7)
    for i in range(2):
        q, zero = nominal.q0[i], np.zeros(7)
        assert np.allclose(measured_disturbance(true.arms[i], nominal.arms[i], hold, i, q, zero, zero), ref[i])
        JbarT = true.arms[i].dynamically_consistent_inverse(q).T
        assert np.allclose(measured_disturbance(true.arms[i], nominal.arms[i], hold, i, q, zero, tau_r),
                           ref[i] + JbarT @ tau_r)


def test_robust_term_reduces_the_sag_of_the_unknown_payload(beam):
    """Closed chain, true arms as plant, each arm's term on its own arm: the 2 kg payloads sag the
    beam by centimetres under the hold; the torque-level term about q0 cuts that by > 2x."""
    nominal, true, hold = beam
    plain = run_hold(true, hold, 0.3, 1e-3)
    robust = run_hold(true, _robust(nominal, hold), 0.3, 1e-3)
    assert plain.dp[-1] > 0.02, "the unknown payload had no visible effect"
    assert robust.dp[-1] < 0.5 * plain.dp[-1], "the robust term did not reduce the sag"
    assert np.all(robust.in_layer), "left the boundary layer: chattering"
    limits = np.array([a.effort_limit for a in nominal.arms])
    assert robust.peak_over_limit(limits) < 1.0, "beyond the Panda's joint torque limits"


def test_the_in_layer_term_is_the_credited_end_effector_stiffness_and_damping(beam):
    """docs/lemma3.md section 7: inside the layer, (3.81) maps the term at the rest pose to
    ``J_bar^T tau_r = -(K_x dx + D_x dx_dot)`` to first order, dx the EE pose change (forward
    kinematics) and dx_dot = J v the EE twist of a joint motion in the range of J_bar."""
    nominal, true, hold = beam
    ctrl = _robust(nominal, hold)
    K_x, D_x = credited_terms(true, ctrl)
    arm, q0 = true.arms[0], nominal.q0[0]
    rng = np.random.default_rng(1)
    dq, dv = arm.dynamically_consistent_inverse(q0) @ rng.normal(size=6), rng.normal(size=7)
    Jb, M0 = arm.dynamically_consistent_inverse(q0), arm.ee_pose(q0)
    errors = []
    for step in (1e-3, 1e-4):
        q, v = q0 + step * dq, step * Jb @ arm.jacobian(q0) @ dv
        assert ctrl.in_layer(0, q, v)
        M = arm.ee_pose(q)
        dx = np.concatenate([M.translation - M0.translation, pin.log3(M.rotation @ M0.rotation.T)])
        mapped = Jb.T @ ctrl.robust_torque(0, q, v)
        errors.append(np.linalg.norm(mapped + K_x[0] @ dx + D_x[0] @ (arm.jacobian(q0) @ v)) / np.linalg.norm(mapped))
    assert errors[0] < 1e-2 and errors[1] < 0.2 * errors[0], errors      # first order: the error falls with the step


def test_theorem_7_with_the_credited_term_bounds_the_sag_within_10x(beam):
    """The credited variant holds and is within 10x of the observed sag on a 0.3 s hold with the
    term in its layer, where Theorem 7 with the term as a disturbance is more than 10x off; per axis
    (docs/lemma3.md section 7) it is within 10x for the rotation too, which the norms' bound is not:
    they turn the payloads' vertical net force into rotation through the coupled block's norm."""
    nominal, true, hold = beam
    ctrl = _robust(nominal, hold)
    run = run_hold(true, ctrl, 0.3, 1e-3)
    r = nominal.grasp_vectors(nominal.object_pose0)
    lin = hold_linearization(true, ImpedanceParams())
    K_x, D_x = credited_terms(true, ctrl)
    dyn = credited_linearization(lin, r, K_x, D_x)
    net = np.einsum("nij,tnj->ti", grasp_blocks(r), credited_disturbance(run, r, K_x, D_x))
    credited = peak_gains(dyn).bound(np.linalg.norm(net[:, :3], axis=1).max(), np.linalg.norm(net[:, 3:], axis=1).max())
    per_axis = axis_gains(dyn, HORIZON_DECAYS).bound(np.abs(net).max(axis=0))
    plain = theorem7_pose_bound(peak_gains(lin), r, run.h_force.max(axis=0), run.h_torque.max(axis=0))[0]
    observed = run.dp.max(), run.dtheta.max()
    assert observed[0] <= credited[0] <= 10 * observed[0], (observed, credited)
    assert plain > 10 * observed[0], (observed, plain)
    for axis, name in enumerate(("position", "rotation")):
        assert observed[axis] <= per_axis[axis] <= 10 * observed[axis], (name, observed, per_axis)
    assert credited[1] > 10 * observed[1], "the norms' rotation bound was expected loose here"


def test_the_low_pass_split_bounds_the_chattering_weighted_hold_within_10x(beam):
    """docs/lemma3.md section 7: the weighted design at epsilon = 0.05 leaves its layer and its net
    torque changes sign every 1 ms step; the per-axis bound by the sup is more than 10x above the
    observed rotation, the low-pass split holds and is within 10x (0.3 s hold)."""
    nominal, true, hold = beam
    ctrl = _robust(nominal, hold, rho=RHO_W, design="weighted")
    with np.errstate(all="ignore"):
        run = run_hold(true, ctrl, 0.3, 1e-3)
    r = nominal.grasp_vectors(nominal.object_pose0)
    K_x, D_x = credited_terms(true, ctrl)
    dyn = credited_linearization(hold_linearization(true, ImpedanceParams()), r, K_x, D_x)
    net = np.einsum("nij,tnj->ti", grasp_blocks(r), credited_disturbance(run, r, K_x, D_x))
    assert run.in_layer.mean() < 0.1 and run.chattering() > 10.0, "expected the term to chatter"
    split = split_bound(dyn, net, 1e-3, split_corners(1e-3), HORIZON_DECAYS)
    plain = axis_gains(dyn, HORIZON_DECAYS).bound(np.abs(net).max(axis=0))
    observed = run.dp.max(), run.dtheta.max()
    assert plain[1] > 10 * observed[1], (observed, plain)
    assert observed[0] <= split.position <= 10 * observed[0], (observed, split)
    assert observed[1] <= split.rotation <= 10 * observed[1], (observed, split)


def test_the_rotation_floor_is_attained_by_one_arms_constant_force(beam):
    """docs/lemma3.md section 7, a priori: the force of ``rotation_floor`` (one arm, its bound, the
    worst direction: vertical, 0.4 m from the COM) drives the linearization (3.83), exactly discretized,
    to that rotation; the same force along the grasp's lever arm (y) turns the beam less."""
    nominal, true, _ = beam
    r = nominal.grasp_vectors(nominal.object_pose0)
    dyn = hold_linearization(true, ImpedanceParams())
    F = [18.0, 0.0]
    floor = rotation_floor(dyn, r, F)
    C = np.linalg.solve(dyn.K, grasp_blocks(r)[0])[3:, :3]
    u = np.linalg.svd(C)[2][0]
    Minv = np.linalg.inv(dyn.M)
    A = np.block([[np.zeros((6, 6)), np.eye(6)], [-Minv @ dyn.K, -Minv @ dyn.D]])
    for f, attains in ((F[0] * u, True), (F[0] * np.array([0.0, 1.0, 0.0]), False)):   # along its lever arm
        B = np.concatenate([np.zeros(6), Minv @ grasp_blocks(r)[0] @ np.concatenate([f, np.zeros(3)])])
        Z = np.zeros((13, 13))
        Z[:12, :12], Z[:12, 12] = A, B
        x = (expm(Z * 20.0) @ np.concatenate([np.zeros(12), [1.0]]))[:12]    # 20 s from rest under f
        rot = np.linalg.norm(x[3:6])
        assert np.isclose(rot, floor, rtol=1e-6) if attains else rot < 0.5 * floor, (rot, floor)
