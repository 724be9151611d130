"""Spatial helpers against independent definitions (cross product, finite differences)."""

import numpy as np
import pinocchio as pin

from coop_pin.model.spatial import (
    angular_velocity_from_quat_rate,
    dexp3_inverse,
    quat_rate,
    quat_rate_matrix,
    quat_wxyz,
    se3_from_xyz_rpy,
    skew,
    transport_twist,
)

FD_STEP = 1e-6
FD_TOL = 1e-8


def test_skew_is_cross_product():
    rng = np.random.default_rng(0)
    a, b = rng.normal(size=(2, 5, 3))
    assert np.allclose(np.einsum("nij,nj->ni", skew(a), b), np.cross(a, b), atol=1e-14)


def test_quaternion_rate_matches_finite_differences():
    """(2.12) corrected: dq/dt = 1/2 E(q) (0, w_body); w world from a rotating frame."""
    rng = np.random.default_rng(1)
    for _ in range(20):
        R, w = pin.exp3(rng.normal(size=3)), rng.normal(size=3)
        q_minus, q_plus = quat_wxyz(pin.exp3(-w * FD_STEP) @ R), quat_wxyz(pin.exp3(w * FD_STEP) @ R)
        dq_fd = (q_plus - q_minus) / (2 * FD_STEP)
        q = quat_wxyz(R)
        assert np.allclose(quat_rate(q, w), dq_fd, atol=FD_TOL), "quaternion rate wrong"
        assert np.allclose(angular_velocity_from_quat_rate(q, dq_fd), w, atol=FD_TOL), "inverse map wrong"


def test_dexp3_inverse_is_the_rate_of_exponential_coordinates():
    """``R(t) = exp(S(theta + t theta_dot)) R_0`` turns at w (world axes, central differences of
    R R^T) exactly when theta_dot = dexp3_inverse(theta, w); at theta = 0 it is the identity."""
    rng = np.random.default_rng(3)
    for _ in range(20):
        theta, w = rng.uniform(-1.5, 1.5, 3), rng.normal(size=3)
        theta_dot = dexp3_inverse(theta, w)
        R_dot = (pin.exp3(theta + FD_STEP * theta_dot) - pin.exp3(theta - FD_STEP * theta_dot)) / (2 * FD_STEP)
        assert np.allclose(pin.unSkew(R_dot @ pin.exp3(theta).T), w, atol=FD_TOL), "dexp^-1 wrong"
    assert np.allclose(dexp3_inverse(np.zeros(3), w), w, atol=1e-15), "identity at theta = 0"


def test_printed_2_12_is_not_the_rate_map():
    """The printed (2.12), (0, w) = E(q) dq/dt, fails on the same data: the errata entry is real."""
    rng = np.random.default_rng(2)
    R, w = pin.exp3(rng.normal(size=3)), rng.normal(size=3)
    q = quat_wxyz(R)
    printed = quat_rate_matrix(q) @ quat_rate(q, w)
    assert not np.allclose(printed[1:], w, atol=1e-3)


def test_quat_rate_matrix_is_left_multiplication():
    rng = np.random.default_rng(3)
    a, b = rng.normal(size=(2, 4))
    qa, qb = pin.Quaternion(a[0], *a[1:]), pin.Quaternion(b[0], *b[1:])
    x, y, z, w = (qa * qb).coeffs()
    assert np.allclose(quat_rate_matrix(a) @ b, [w, x, y, z], atol=1e-12)


def test_se3_from_xyz_rpy_is_urdf_convention():
    rpy = np.array([0.3, -0.2, 1.1])
    expected = pin.utils.rotate("z", rpy[2]) @ pin.utils.rotate("y", rpy[1]) @ pin.utils.rotate("x", rpy[0])
    M = se3_from_xyz_rpy([1, 2, 3], rpy)
    assert np.allclose(M.rotation, expected, atol=1e-14) and np.allclose(M.translation, [1, 2, 3])


def test_transport_twist_is_rigid_body_velocity():
    """(2.31): the velocity of a point moved along a rotating body, by finite differences."""
    rng = np.random.default_rng(4)
    v, w, r = rng.normal(size=(3, 3))
    p_b = lambda t: v * t + pin.exp3(w * t) @ r  # noqa: E731
    v_b = (p_b(FD_STEP) - p_b(-FD_STEP)) / (2 * FD_STEP)
    assert np.allclose(transport_twist(np.r_[v, w], r)[:3], v_b, atol=FD_TOL)
