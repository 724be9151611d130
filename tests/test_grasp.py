"""Grasp kinematics (2.39)-(2.45) and the derived relative constraint (3.7)/(3.8), checked
against the kinematics of a rigidly moving body and against statics by cross products."""

import numpy as np
import pinocchio as pin
import pytest

from coop_pin.model.grasp import (constraint_matrix, grasp_blocks, constraint_vector, grasp_matrix, relative_constraint_matrix,
                            relative_constraint_vector)

FD_STEP = 1e-4
FD_TOL = 1e-6


def _rigid_motion(rng, N):
    """Object COM path and N body-fixed points: r (N, 3), w, and classical accelerations by FD."""
    p0, v, a, w0, wd = rng.normal(size=(5, 3))
    R0, o_r = pin.exp3(rng.normal(size=3)), rng.normal(size=(N, 3))

    def pose(t):
        # R = exp(phi(t)) R0, phi = w0 t + wd t^2 / 2: at t = 0, w = w0 and w_dot = wd + w0 x w0 / 2 = wd
        R = pin.exp3(w0 * t + 0.5 * wd * t**2) @ R0
        return p0 + v * t + 0.5 * a * t**2, R

    def points(t):
        p, R = pose(t)
        return p, p + o_r @ R.T

    h = FD_STEP
    (pm, Pm), (pc, Pc), (pp, Pp) = points(-h), points(0.0), points(h)
    acc_o, acc_i = (pp - 2 * pc + pm) / h**2, (Pp - 2 * Pc + Pm) / h**2
    return Pc - pc, w0, acc_o, acc_i, wd


@pytest.mark.parametrize("N", [1, 2, 3, 6])
def test_constraint_A_prime_holds_for_a_rigid_motion(N):
    """A' x_dd' = b' (2.39) for object + EE accelerations of a rigidly moving body."""
    rng = np.random.default_rng(N)
    r, w, acc_o, acc_i, wd = _rigid_motion(rng, N)
    xdd = np.concatenate([np.r_[acc_o, wd]] + [np.r_[acc_i[i], wd] for i in range(N)])
    assert np.allclose(constraint_matrix(r) @ xdd, constraint_vector(r, w), atol=FD_TOL * 10)


def test_grasp_matrix_is_statics_about_the_com():
    """h_o = G h_bar (2.43): total force and moment about the COM of wrenches at the EEs."""
    rng = np.random.default_rng(10)
    r, h = rng.normal(size=(4, 3)), rng.normal(size=(4, 6))
    f = h[:, :3].sum(0)
    t = (np.cross(r, h[:, :3]) + h[:, 3:]).sum(0)
    assert np.allclose(grasp_matrix(r) @ h.ravel(), np.r_[f, t], atol=1e-12)
    assert np.allclose(constraint_matrix(r)[:, :6], -grasp_matrix(r).T)
    assert np.array_equal(np.hstack(grasp_blocks(r)), grasp_matrix(r)), "blocks do not stack into G"


@pytest.mark.parametrize("N", [2, 3, 5])
@pytest.mark.parametrize("j", [0, 1])
def test_relative_constraint_is_in_kernel_of_G_and_holds_for_rigid_motion(N, j):
    rng = np.random.default_rng(20 + N)
    r, w, _, acc_i, wd = _rigid_motion(rng, N)
    A = relative_constraint_matrix(r, j)
    assert np.allclose(grasp_matrix(r) @ A.T, 0, atol=1e-12), "G A^T = 0 (3.13)"
    assert np.linalg.matrix_rank(A) == 6 * (N - 1)
    xdd = np.concatenate([np.r_[acc_i[i], wd] for i in range(N)])
    assert np.allclose(A @ xdd, relative_constraint_vector(r, w, j), atol=FD_TOL * 10)


def test_bad_shapes_are_named():
    with pytest.raises(ValueError, match=r"shape \(3,\); expected \(N, 3\)"):
        grasp_matrix(np.zeros(3))
    with pytest.raises(ValueError, match="reference end effector j=2"):
        relative_constraint_matrix(np.zeros((2, 3)), j=2)
