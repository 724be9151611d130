"""Biased grasps in SE(3), (4.4) and (4.8)-(4.13): checked against direct rigid-body
mechanics (sum of forces and of moments about the COM), numerical pseudo-inverses and
Pinocchio's quaternion convention."""

import numpy as np
import pinocchio as pin
import pytest

from coop_pin.estimation.grasp_uncertainty import (
    augmented_grasp_matrix,
    augmented_grasp_pinv,
    estimated_internal_wrench,
    external_wrench_leak,
    grasp_error_matrix,
    internal_wrench_leak,
    rotation_from_quaternion_thesis,
    split_wrench,
    stacked_rotation,
)
from coop_pin.model.errors import InputError
from coop_pin.model.grasp import relative_constraint_matrix, relative_constraint_vector

TOL = 1e-10


def _rand_grasp(rng, N):
    r = rng.uniform(-0.6, 0.6, (N, 3))
    oR = np.array([pin.exp3(rng.normal(size=3)) for _ in range(N)])
    return r, oR


def _object_wrench_direct(r, oR, h_ee):
    """Net wrench on the object about its COM from EE-frame wrenches: sum f, sum t + r x f."""
    f_tot, t_tot = np.zeros(3), np.zeros(3)
    for r_i, R_i, h in zip(r, oR, h_ee.reshape(-1, 6)):
        f, t = R_i @ h[:3], R_i @ h[3:]
        f_tot += f
        t_tot += t + np.cross(r_i, f)
    return np.concatenate([f_tot, t_tot])


def test_printed_quaternion_rotation_4_4_is_passive():
    rng = np.random.default_rng(0)
    for _ in range(5):
        q = rng.normal(size=4)
        q /= np.linalg.norm(q)
        R_pin = pin.Quaternion(q[0], *q[1:]).toRotationMatrix()   # (w, x, y, z) constructor
        assert np.allclose(rotation_from_quaternion_thesis(q), R_pin.T, atol=TOL), \
            "(4.4) should be the transpose of the active rotation of q"


def test_augmented_grasp_matrix_is_direct_mechanics():
    rng = np.random.default_rng(1)
    r, oR = _rand_grasp(rng, 3)
    h = rng.normal(size=18)
    assert np.allclose(augmented_grasp_matrix(r, oR) @ h, _object_wrench_direct(r, oR, h), atol=TOL), \
        "calG (4.9) differs from summing EE wrenches about the COM"


def test_pinv_4_10_is_moore_penrose():
    rng = np.random.default_rng(2)
    r, oR = _rand_grasp(rng, 4)
    assert np.allclose(augmented_grasp_pinv(r, oR), np.linalg.pinv(augmented_grasp_matrix(r, oR)), atol=1e-9), \
        "calR G^+ (4.10) is not the pseudo-inverse of calG"
    assert np.allclose(stacked_rotation(oR) @ stacked_rotation(oR).T, np.eye(24), atol=TOL)


def test_error_matrix_4_11_vanishes_only_for_exact_grasps():
    rng = np.random.default_rng(3)
    r, oR = _rand_grasp(rng, 2)
    assert np.abs(grasp_error_matrix(r, oR, r, oR)).max() < 1e-10, "U must vanish for exact grasps"
    r_hat = r + np.array([[0.0, 0.05, 0.0], [0.0, 0.0, 0.0]])
    U = grasp_error_matrix(r, oR, r_hat, oR)
    assert np.abs(U).max() > 1e-3, "a 5 cm displacement bias must give U != 0"
    assert np.abs(U).max() < 1.0


def test_orientation_bias_tilts_lift_force():
    """Two arms lift a beam (1.75 kg, grasps at y = -+0.4 m, EE axes = object axes);
    arm 2 believes its frame is turned by alpha about x: the vertical force drops to
    m g (1 + cos alpha) / 2 and a lateral force m g sin(alpha) / 2 appears."""
    m, g, alpha = 1.75, 9.81, 0.2
    r = np.array([[0.0, -0.4, 0.0], [0.0, 0.4, 0.0]])
    oR = np.array([np.eye(3), np.eye(3)])
    oR_hat = np.array([np.eye(3), pin.exp3(np.array([alpha, 0.0, 0.0]))])
    h_d = np.array([0.0, 0.0, m * g, 0.0, 0.0, 0.0])
    leak = external_wrench_leak(r, oR, r, oR_hat, h_d)
    expect_f = np.array([0.0, m * g * np.sin(alpha) / 2, m * g * (1 + np.cos(alpha)) / 2])
    assert np.allclose(np.abs(leak.object_wrench[:3]), np.abs(expect_f), atol=1e-9), leak.object_wrench
    assert np.allclose(leak.object_wrench, (np.eye(6) + grasp_error_matrix(r, oR, r, oR_hat)) @ h_d, atol=1e-9), \
        "applied wrench must equal (I + U) h_o^d, (4.8)/(4.11)"
    assert np.linalg.norm(leak.internal) > 0.1, "biased allocation must squeeze the beam"


def test_split_wrench_is_orthogonal_decomposition():
    rng = np.random.default_rng(4)
    r, oR = _rand_grasp(rng, 3)
    h = rng.normal(size=18)
    s = split_wrench(r, oR, h)
    G = augmented_grasp_matrix(r, np.array([np.eye(3)] * 3))
    assert np.abs(G @ s.internal).max() < 1e-10, "internal part must lie in ker G"
    assert abs(s.internal @ s.external) < 1e-9
    assert np.allclose(s.internal + s.external, stacked_rotation(oR).T @ h, atol=TOL)
    assert np.allclose(s.object_wrench, _object_wrench_direct(r, oR, h), atol=TOL)


def _inertia_and_free_acc(rng, N):
    L = rng.normal(size=(6 * N, 6 * N))
    return L @ L.T + 6 * N * np.eye(6 * N), rng.normal(size=6 * N)


def test_internal_wrench_4_12_exact_grasp_is_internal_and_closes_chain():
    rng = np.random.default_rng(5)
    r, _ = _rand_grasp(rng, 3)
    oR = np.array([np.eye(3)] * 3)       # EE axes = object axes: (4.12) reduces to (3.10)
    M, xdd = _inertia_and_free_acc(rng, 3)
    w = rng.normal(size=3)
    h = estimated_internal_wrench(M, r, oR, w, xdd)
    G = augmented_grasp_matrix(r, oR)
    assert np.abs(G @ h).max() < 1e-9, "Theorem 2: (3.10) wrenches are internal"
    xdd_c = xdd + np.linalg.solve(M, h)
    A, b = relative_constraint_matrix(r), relative_constraint_vector(r, w)
    assert np.abs(A @ xdd_c - b).max() < 1e-9, "constrained accelerations must satisfy A xdd = b"


def test_internal_wrench_leak_grows_with_bias():
    rng = np.random.default_rng(6)
    r, oR = _rand_grasp(rng, 3)
    M, xdd = _inertia_and_free_acc(rng, 3)
    w = rng.normal(size=3)
    exact = internal_wrench_leak(M, r, oR, r, oR, w, xdd)
    assert np.abs(exact.object_wrench).max() < 1e-9, "no leak with exact grasps"
    leaks = []
    for eps in (1e-3, 1e-2, 1e-1):
        r_hat = r + eps * np.array([[1.0, 0, 0], [0, 1.0, 0], [0, 0, 1.0]])
        leaks.append(np.linalg.norm(internal_wrench_leak(M, r, oR, r_hat, oR, w, xdd).object_wrench))
    assert 0 < leaks[0] < leaks[1] < leaks[2], f"leak should grow with the bias: {leaks}"


def test_bad_rotations_named():
    for oR in (np.zeros((3, 3, 3)), np.zeros((2, 3, 3)), np.array([np.eye(3), np.diag([1.0, 1.0, 1.1])])):
        with pytest.raises(InputError) as e:
            augmented_grasp_matrix(np.zeros((2, 3)), oR)
        assert e.value.name == "oR" and np.array_equal(e.value.value, oR), "two grasps need two rotation matrices"
