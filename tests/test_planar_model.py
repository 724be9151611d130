"""SE(2) force/velocity model (4.41)-(4.49) and kinematic controller (4.50)-(4.51).

Gauss' principle (4.48) is checked against an independent formulation: the compliance-
weighted least-squares fit of one rigid-body twist to the desired EE twists (normal
equations), which is what minimizing (xdot - xdot^d)^T C^-1 (xdot - xdot^d) over rigid
motions means."""

import numpy as np

from coop_pin.estimation.planar import (
    AdaptiveCooperation,
    constraint_matrix,
    desired_ee_twists,
    force_velocity_response,
    rot2,
    s_op,
    twist_transform,
)

TOL = 1e-10


def _rigid_twists(r, twist_o):
    """EE twists of a rigid body with twist_o at the origin: v_i = v_o + omega s(r_i)."""
    return np.column_stack([twist_o[:2] + twist_o[2] * s_op(r), np.full(len(r), twist_o[2])])


def _spd(rng, N):
    L = rng.normal(size=(N, 3, 3))
    return L @ np.swapaxes(L, 1, 2) + 0.5 * np.eye(3)


def test_constraint_matrix_kernel_is_rigid_motion():
    rng = np.random.default_rng(0)
    r = rng.normal(size=(4, 2))
    A = constraint_matrix(r)
    assert np.abs(A @ _rigid_twists(r, rng.normal(size=3)).ravel()).max() < TOL
    assert np.linalg.matrix_rank(A) == 9, "3(N-1) independent constraints"


def test_gauss_4_48_equals_weighted_rigid_fit():
    rng = np.random.default_rng(1)
    N = 4
    r, C, xd = rng.normal(size=(N, 2)), _spd(rng, N), rng.normal(size=(N, 3))
    res = force_velocity_response(r, C, xd)
    # independent: twist_o minimizing sum (T_i xi - xd_i)^T C_i^-1 (T_i xi - xd_i)
    T = np.array([[[1, 0, -ri[1]], [0, 1, ri[0]], [0, 0, 1]] for ri in r], dtype=float)
    Ci = np.linalg.inv(C)
    H = np.einsum("iab,ibc,icd->ad", np.swapaxes(T, 1, 2), Ci, T)
    g = np.einsum("iab,ibc,ic->a", np.swapaxes(T, 1, 2), Ci, xd)
    xdot = np.einsum("iab,b->ia", T, np.linalg.solve(H, g))
    assert np.allclose(res.xdot, xdot, atol=1e-9), "(4.48) differs from the rigid least-squares fit"
    assert np.allclose(res.h, np.einsum("iab,ib->ia", Ci, xdot - xd), atol=1e-9), "h = C^-1 (xdot - xdot^d) (4.61)"


def test_wrenches_are_internal_and_origin_independent():
    rng = np.random.default_rng(2)
    r, C, xd = rng.normal(size=(3, 2)), _spd(rng, 3), rng.normal(size=(3, 3))
    h = force_velocity_response(r, C, xd).h
    assert np.abs(h[:, :2].sum(0)).max() < 1e-9, "(4.40): forces sum to zero"
    moment = h[:, 2].sum() + np.sum(r[:, 0] * h[:, 1] - r[:, 1] * h[:, 0])
    assert abs(moment) < 1e-9, "no net moment: the wrenches are internal (h_o = 0, Assumption 6)"
    h_shift = force_velocity_response(r + np.array([3.0, -1.0]), C, xd).h
    assert np.allclose(h, h_shift, atol=1e-9), "(4.49) only fixes a convention; h must not depend on it"


def test_controller_with_exact_grasps_gives_zero_force_and_tracks():
    rng = np.random.default_rng(3)
    r_true, phi_true = rng.normal(size=(3, 2)), rng.uniform(-np.pi, np.pi, 3)
    sim = AdaptiveCooperation(r_true, phi_true, r_true, phi_true, np.diag([0.01, 0.02, 0.03]), 1.0, 1.0)
    for _ in range(3):
        pose, twist = rng.normal(size=3), rng.normal(size=3)
        xdot1, meas = sim.respond(pose, r_true, phi_true, twist)
        assert np.abs(meas.forces).max() < 1e-9, "exact grasps must give zero force (4.53)"
        assert np.allclose(xdot1, twist, atol=1e-12), "EE 1 must move with the desired object twist"


def test_force_balance_4_63_in_frame_1():
    rng = np.random.default_rng(4)
    r_true, phi_true = rng.normal(size=(2, 2)), rng.uniform(-np.pi, np.pi, 2)
    sim = AdaptiveCooperation(r_true, phi_true, r_true + 0.1, phi_true - 0.2, np.diag([0.01] * 3), 1.0, 1.0)
    _, meas = sim.respond(rng.normal(size=3), r_true + 0.1, phi_true - 0.2, rng.normal(size=3))
    total = meas.forces[0] + np.einsum("jab,jb->a", rot2(phi_true), meas.forces[1:])
    assert np.abs(meas.forces).max() > 1e-2 and np.abs(total).max() < 1e-9, "(4.63)"


def _printed_4_51(v, omega, r_hat, phi_hat):
    """(4.51) exactly as printed: R(phi_hat) [v - omega s(r_hat)]."""
    lin = np.einsum("jab,jb->ja", rot2(phi_hat), v - omega * s_op(r_hat))
    return np.vstack([np.r_[v, omega], np.column_stack([lin, np.full(len(lin), omega)])])


def test_printed_controller_4_51_is_not_rigid():
    """With exact estimates the printed (4.51) still commands a non-rigid motion (forces);
    the implemented one commands the rigid motion."""
    r, phi = np.array([[1.0, 0.0], [0.5, -0.86]]), np.array([np.pi, np.pi / 2])
    v, omega = np.array([0.2, 0.1]), np.pi / 20
    rel = np.vstack([[0.0, 0.0], r])
    T = twist_transform(np.r_[0.0, phi])
    C = np.broadcast_to(0.01 * np.eye(3), (3, 3, 3))
    for xd_local, rigid in ((desired_ee_twists(v, omega, r, phi), True), (_printed_4_51(v, omega, r, phi), False)):
        h = force_velocity_response(rel, C, np.einsum("iab,ib->ia", T, xd_local)).h
        assert (np.abs(h).max() < 1e-9) == rigid, (rigid, np.abs(h).max())


def test_projection_4_79_as_printed_is_zero_on_the_circle():
    """(4.79) prints I - u^T u (a scalar times I): zero for a unit vector, so (4.78) would never
    adapt; I - u u^T is the tangent projection the text describes."""
    u = np.array([np.cos(0.7), np.sin(0.7)])
    g = np.array([0.3, -1.2])
    assert np.allclose((1.0 - u @ u) * np.eye(2) @ g, 0.0)
    tangent = (np.eye(2) - np.outer(u, u)) @ g
    assert abs(u @ tangent) < 1e-15 and np.linalg.norm(tangent) > 0.1


def test_orientation_regressor_4_67_only_valid_at_zero_angle():
    """d(^1 f_1_hat)/d(phi_hat_1j) with ^1f_1_hat = -sum R(phi_hat_1j) ^j f_j (4.65): finite
    differences give -s(R(phi_hat) ^j f_j); (4.58) prints s(^j f_j), right only up to sign and
    only where R(phi_hat) = I (phi = 0, where (4.67) linearizes)."""
    f_j, h = np.array([0.8, -0.3]), 1e-6
    for phi in (0.0, np.pi / 2, np.pi):
        fd = -(rot2(phi + h) @ f_j - rot2(phi - h) @ f_j) / (2 * h)
        assert np.allclose(fd, -s_op(rot2(phi) @ f_j), atol=1e-8)
        printed = s_op(f_j)
        assert np.allclose(fd, -printed, atol=1e-8) == (phi == 0.0), phi
