"""Persistent excitation (A.12) and Propositions 2-4, with constructed PE and non-PE motions,
and the joint targets of the rotation drive that excites the real arms.

Expected values: the closed-form Gram of a coning motion, the determinant identity
``det(S(a) + S(w)^2) = -|w x a|^2`` (expanded by hand), finite differences of the planar
model (4.30), and rank arguments."""

from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

from coop_pin import load_scenario
from coop_pin.estimation.excitation import (
    displacement_regressor,
    orientation_regressor,
    pe_measure,
    planar_sensitivity,
    proposition2_margin,
    proposition4_margin,
)
from coop_pin.estimation.planar import PlanarMeasurement, rot2, s_op, velocity_regressor
from coop_pin.experiments.rotation_drive import joint_targets
from coop_pin.model.errors import InputError

T = np.linspace(0.0, 4 * np.pi, 4001)


def coning(t, a=0.7, b=0.4):
    """omega = (a cos t, a sin t, b): direction changes, omega_dot not parallel to omega."""
    return np.stack([a * np.cos(t), a * np.sin(t), np.full_like(t, b)], -1)


def test_pe_measure_of_coning_motion_matches_closed_form():
    a, b = 0.7, 0.4
    m = pe_measure(orientation_regressor(coning(T, a, b)), T, 2 * np.pi)
    # Gram over one period: 2 pi |w|^2 I - int w w^T = diag(pi a^2 + 2 pi b^2, same, 2 pi a^2)
    expected = min(np.pi * a * a + 2 * np.pi * b * b, 2 * np.pi * a * a)
    assert np.allclose(m.lambda_min, expected, rtol=1e-5), (m.lambda_min.min(), expected)
    assert m.alpha1 > 0


def test_constant_axis_is_not_pe_for_orientation_or_displacement():
    """Prop. 2/3: omega along a fixed axis with varying magnitude (omega_dot in Im(omega))."""
    axis = np.array([0.3, -0.2, 0.9]) / np.linalg.norm([0.3, -0.2, 0.9])
    mag = 1.0 + 0.5 * np.sin(T)
    w, wd = mag[:, None] * axis, (0.5 * np.cos(T))[:, None] * axis
    assert np.max(proposition2_margin(w, wd)) < 1e-12
    for W in (orientation_regressor(w), displacement_regressor(w, wd)):
        m = pe_measure(W, T, 1.0)
        assert m.alpha1 < 1e-9 * m.alpha2, "a fixed rotation axis must not be exciting"


def test_displacement_regressor_determinant_identity():
    rng = np.random.default_rng(0)
    for _ in range(20):
        w, a = rng.normal(size=3), rng.normal(size=3)
        det = np.linalg.det(displacement_regressor(w, a))
        assert abs(det + proposition2_margin(w, a) ** 2) < 1e-10, "det W_r = -|w x w_dot|^2 (Prop. 3)"
    w = rng.normal(size=3)
    assert np.linalg.matrix_rank(displacement_regressor(w, 2.5 * w)) == 2


def test_coning_motion_displacement_is_pe():
    w = coning(T)
    wd = np.stack([-0.7 * np.sin(T), 0.7 * np.cos(T), 0 * T], -1)
    assert pe_measure(displacement_regressor(w, wd), T, 0.5).alpha1 > 1e-3


def test_orientation_prediction_error_is_linear_for_small_errors():
    """(4.17)-(4.19): [R(dq_tilde) - I] ^i omega_o = S(^i omega_o) Theta_tilde + O(|Theta|^2)."""
    w = np.array([0.4, -1.1, 0.6])
    for eps in (1e-3, 1e-4):
        theta = eps * np.array([0.3, -0.5, 0.8])
        R_tilde = pin.exp3(theta).T   # passive rotation, as (4.4)/(4.18): I - S(Theta)
        err = np.linalg.norm((R_tilde - np.eye(3)) @ w - orientation_regressor(w) @ theta)
        assert err < 5 * eps ** 2, f"linearization error {err:.2e} at {eps}"


def _planar_model(v, omega, r, phi):
    return rot2(phi).T @ (v + omega * s_op(r))


def test_planar_sensitivity_4_33_matches_finite_differences():
    v, omega, r, phi, h = np.array([0.3, -0.2]), 0.7, np.array([0.5, -0.9]), 1.2, 1e-6
    S = planar_sensitivity(v, omega, r, phi)
    cols = [(_planar_model(v, omega, r + h * e, phi) - _planar_model(v, omega, r - h * e, phi)) / (2 * h)
            for e in np.eye(2)]
    cols.append((_planar_model(v, omega, r, phi + h) - _planar_model(v, omega, r, phi - h)) / (2 * h))
    assert np.allclose(S, np.column_stack(cols), atol=1e-8)


def _planar_motion(v_world, omega, t, r=(0.5, -0.86), phi=np.pi / 2):
    """Body-frame twist of EE 1 and the sensitivity / velocity regressor of EE 2 over time."""
    theta = omega * t
    v_body = np.einsum("tba,b->ta", rot2(theta), v_world)     # R(theta)^T v_world
    sens = np.array([planar_sensitivity(vb, omega, r, phi) for vb in v_body])
    reg = []
    for vb in v_body:
        vj = _planar_model(vb, omega, r, phi)
        meas = PlanarMeasurement(forces=np.zeros((2, 2)), velocities=np.array([vb, vj]), omega=omega)
        reg.append(velocity_regressor(meas)[0])
    return np.column_stack([v_body, np.full(len(t), omega)]), sens, np.array(reg)


@pytest.mark.parametrize("v_world, omega, pe", [
    (np.array([0.2, 0.1]), np.pi / 20, True),    # thesis 4.4.5: constant world twist
    (np.array([0.0, 0.0]), np.pi / 20, False),   # pure rotation: body twist constant
    (np.array([0.2, 0.1]), 0.0, False),          # pure translation
])
def test_proposition4_constant_world_twist(v_world, omega, pe):
    """Prop. 4 in body axes: the thesis example has omega_dot = 0, violating (4.28), yet its
    body-frame twist is never collinear (4.29) and the regressors are PE: (4.28) is not needed."""
    t = np.linspace(0.0, 10.0, 1001)
    twists, sens, reg = _planar_motion(v_world, omega, t)
    margin = proposition4_margin(twists[0], twists[-1])
    g_sens, g_reg = pe_measure(sens, t, 10.0), pe_measure(reg, t, 10.0)
    if pe:
        assert margin > 1e-3 and g_sens.alpha1 > 1e-4 and g_reg.alpha1 > 1e-6, (margin, g_sens.alpha1, g_reg.alpha1)
    else:
        assert margin < 1e-12
        assert g_sens.alpha1 < 1e-9 * g_sens.alpha2 and g_reg.alpha1 < 1e-9 * max(g_reg.alpha2, 1.0)


def test_bad_window_named():
    W = orientation_regressor(coning(T[:10]))
    with pytest.raises(InputError) as e:
        pe_measure(W, T[:10], 5.0)
    assert (e.value.name, e.value.value) == ("window", 5.0), f"longer than the record's span {T[9] - T[0]} s"


# ---------------------------------------------------------------- the rotation drive's joint targets


@pytest.fixture(scope="module")
def beam():
    return load_scenario(Path(__file__).resolve().parents[1] / "robots" / "dual_panda_beam.toml")


def test_rotation_drive_targets_close_the_chain_on_one_branch(beam):
    """Forward kinematics of every grid target puts each EE on wMo(t) oMee_i (independent of the
    IK's own residual), and the continued IK moves the joints smoothly (no branch switch)."""
    rot = lambda t: [0.15 * np.sin(np.pi * t), 0.15 * np.sin(1.7 * np.pi * t), 0.0]  # noqa: E731
    t, q = joint_targets(beam, rot, 0.5, 0.01)
    for tk, qk in zip(t, q):
        wMo = beam.object_pose0 * pin.SE3(pin.exp3(np.asarray(rot(tk))), np.zeros(3))
        for arm, qi, g in zip(beam.arms, qk, beam.grasps):
            gap = arm.ee_pose(qi).inverse() * (wMo * g)
            assert np.linalg.norm(gap.translation) < 1e-11 and np.linalg.norm(pin.log3(gap.rotation)) < 1e-11
    assert np.abs(np.diff(q, axis=0)).max() < 0.05, "targets jump between grid points"
    assert np.allclose(q[0], np.array(beam.q0), atol=1e-10), "t = 0 must be the scenario's closed configuration"


def test_rotation_drive_names_a_branch_switch(beam):
    """A half-radian step of the object rotation between two grid points is reported as a jump."""
    with pytest.raises(InputError) as err:
        joint_targets(beam, lambda t: [0.0, 0.5 if t > 0.015 else 0.0, 0.0], 0.05, 0.01)
    assert err.value.name == "grid" and err.value.value == 0.01
