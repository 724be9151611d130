"""Grasp kinematics (2.39)-(2.45) and the derived relative constraint (3.7)/(3.8), checked
against the kinematics of a rigidly moving body, against statics by cross products and
against Pinocchio's dual action matrix."""

import numpy as np
import pinocchio as pin
import pytest
from scipy.linalg import block_diag

from coop_pin.model.errors import InputError
from coop_pin.model.grasp import (
    constraint_matrix,
    constraint_vector,
    grasp_blocks,
    grasp_blocks_and_bias,
    grasp_congruence,
    grasp_matrix,
    grasp_twists,
    relative_constraint_matrix,
    relative_constraint_vector,
)
from coop_pin.model.spatial import transport_twist

FD_STEP = 1e-4
FD_TOL = 1e-6
ROUND_OFF = 1e-12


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


def test_grasp_blocks_are_pinocchios_dual_action_matrix():
    """G_i (2.45) is the wrench transport of the placement (I, r_i): ``SE3(I, r_i).toDualActionMatrix()``."""
    r = np.random.default_rng(11).normal(size=(5, 3))
    expected = [pin.SE3(np.eye(3), ri).toDualActionMatrix() for ri in r]
    assert np.array_equal(grasp_blocks(r), expected), "G_i differs from Pinocchio's dual action matrix"


def test_grasp_congruence_is_the_block_diagonal_product():
    """sum_i G_i X_i G_i^T = G blockdiag(X_i) G^T, for any (here non-symmetric) 6x6 blocks."""
    rng = np.random.default_rng(12)
    r, X = rng.normal(size=(3, 3)), rng.normal(size=(3, 6, 6))
    G = grasp_matrix(r)
    assert np.allclose(grasp_congruence(grasp_blocks(r), X), G @ block_diag(*X) @ G.T, rtol=0, atol=ROUND_OFF)


def test_grasp_twists_and_the_fused_bias_match_rigid_body_formulas():
    """G_i^T xdot_o is the rigid-body twist at r_i (2.31); b_i = w x (w x r_i) (2.41)."""
    rng = np.random.default_rng(13)
    r, twist_o = rng.normal(size=(4, 3)), rng.normal(size=6)
    w = twist_o[3:]
    expected = [transport_twist(twist_o, ri) for ri in r]
    assert np.allclose(grasp_twists(r, twist_o), expected, rtol=0, atol=ROUND_OFF), "EE twists of a rigid grasp"
    Gb, b = grasp_blocks_and_bias(r, pin.skew(w))
    assert np.array_equal(Gb, grasp_blocks(r)), "the Gauss path's G_i differ from grasp_blocks"
    assert np.allclose(b[:, :3], np.cross(w, np.cross(w, r)), rtol=0, atol=ROUND_OFF) and not b[:, 3:].any()
    assert np.allclose(constraint_vector(r, w), b.ravel(), rtol=0, atol=ROUND_OFF)


def test_bad_shapes_are_named():
    with pytest.raises(InputError) as err:
        grasp_matrix(np.zeros(3))
    assert err.value.name == "r" and np.shape(err.value.value) == (3,)
    with pytest.raises(InputError) as err:
        relative_constraint_matrix(np.zeros((2, 3)), j=2)
    assert err.value.name == "j" and err.value.value == 2
    with pytest.raises(InputError) as err:
        relative_constraint_matrix(np.zeros((1, 3)))
    assert err.value.name == "r"
