"""Effect of biased kinematic grasp parameters in SE(3), (4.8)-(4.13).

A grasp is ``^o r_i`` (object COM to EE origin i, object axes) and the orientation of EE
frame i in the object frame, given here as the rotation matrix ``oR_i`` (maps EE-i axes
into object axes). The thesis' ``R(delta q_i)`` of (4.4) is the passive rotation
``iR_o = oR_i^T`` (it maps object axes into EE axes, as in (4.14)), so the stacked rotation
of (4.3) is ``calR(delta q) = blockdiag(oR_i^T, oR_i^T)_i`` and ``calR^T`` takes stacked
EE-frame wrenches ``[f; t]`` into object axes.

All wrenches are ``[f; t]``; object-frame wrenches are about the object COM.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.linalg

from coop_pin.model import checks as check
from coop_pin.model.errors import InputError
from coop_pin.model.grasp import (
    grasp_matrix,
    grasp_pinv,
    kernel_part,
    relative_constraint_matrix,
    relative_constraint_vector,
)
from coop_pin.model.spatial import skew

ORTHONORMAL_TOL = 1e-9  # max |oR oR^T - I| of a rotation matrix given as a grasp


def _check(r, oR):
    """Grasp vectors r (N, 3) and rotations oR (N, 3, 3) as float arrays, or InputError naming ``oR``."""
    r = np.asarray(r, dtype=float)
    oR = check.array("oR", oR, (len(r), 3, 3))
    if not np.allclose(oR @ np.swapaxes(oR, 1, 2), np.eye(3), atol=ORTHONORMAL_TOL):
        raise InputError("oR", oR, f"{len(r)} rotation matrices (orthonormal within {ORTHONORMAL_TOL:g})")
    return r, oR


def rotation_from_quaternion_thesis(q_wxyz) -> np.ndarray:
    """``R(q) = (eta^2 - eps^T eps) I + 2 eps eps^T - 2 eta S(eps)`` as printed in (4.4).

    This is the transpose of the usual (active) rotation of ``q``: it maps the parent frame's
    axes into the rotated frame's axes.
    """
    eta, eps = float(q_wxyz[0]), np.asarray(q_wxyz[1:], dtype=float)
    return (eta * eta - eps @ eps) * np.eye(3) + 2 * np.outer(eps, eps) - 2 * eta * skew(eps)


def stacked_rotation(oR) -> np.ndarray:
    """``calR(delta q)`` of (4.3), shape (6N, 6N): ``blockdiag(oR_i^T, oR_i^T)``, object -> EE axes."""
    oR = np.asarray(oR, dtype=float)
    return scipy.linalg.block_diag(*[scipy.linalg.block_diag(R.T, R.T) for R in oR])


def augmented_grasp_matrix(r, oR) -> np.ndarray:
    """Augmented grasp matrix (4.9) ``calG = G(r) calR^T(delta q)``, shape (6, 6N).

    Maps stacked EE wrenches, each in its own EE frame, to the object wrench at the COM in
    object axes.
    """
    r, oR = _check(r, oR)
    return grasp_matrix(r) @ stacked_rotation(oR).T


def augmented_grasp_pinv(r, oR) -> np.ndarray:
    """``calG^+ = calR(delta q) G^+(r)`` of (4.10), shape (6N, 6): the Moore-Penrose inverse."""
    r, oR = _check(r, oR)
    return stacked_rotation(oR) @ grasp_pinv(grasp_matrix(r))


def grasp_error_matrix(r, oR, r_hat, oR_hat) -> np.ndarray:
    """``U(r_tilde, delta q_tilde) = calG(r, dq) calG^+(r_hat, dq_hat) - I_6`` of (4.11), shape (6, 6)."""
    return augmented_grasp_matrix(r, oR) @ augmented_grasp_pinv(r_hat, oR_hat) - np.eye(6)


@dataclass(frozen=True)
class WrenchLeak:
    """How a wrench command computed with biased grasps splits under the true grasp.

    Attributes
    ----------
    object_wrench : ndarray, shape (6,)
        Net wrench the command produces on the object, object axes, COM (``G(r)`` of it).
    internal : ndarray, shape (6N,)
        Part of the command (object axes) in ``ker G(r)``: squeezing, no net effect.
    external : ndarray, shape (6N,)
        Part in ``Im G(r)^T``: ``internal + external`` is the command in object axes.
    """

    object_wrench: np.ndarray
    internal: np.ndarray
    external: np.ndarray


def split_wrench(r, oR, h_ee) -> WrenchLeak:
    """Split stacked EE-frame wrenches ``h_ee`` (6N,) under the true grasp ``(r, oR)``."""
    r, oR = _check(r, oR)
    h_obj = stacked_rotation(oR).T @ np.asarray(h_ee, dtype=float)
    G = grasp_matrix(r)
    internal = kernel_part(G, h_obj)
    return WrenchLeak(object_wrench=G @ h_obj, internal=internal, external=h_obj - internal)


def external_wrench_leak(r, oR, r_hat, oR_hat, h_o_desired) -> WrenchLeak:
    """The allocated external wrenches (4.13) ``calG^+(r_hat, dq_hat) h_o^d`` applied under the
    true grasp: ``object_wrench = (I + U) h_o^d`` (4.8)/(4.11), ``internal`` the squeezing it causes."""
    h_cmd = augmented_grasp_pinv(r_hat, oR_hat) @ np.asarray(h_o_desired, dtype=float)
    return split_wrench(r, oR, h_cmd)


def estimated_internal_wrench(M, r_hat, oR_hat, omega, xdd_ee) -> np.ndarray:
    """Internal wrenches (4.12) computed from grasp estimates, object axes, shape (6N,).

    ``h_int_hat = A_hat^T (A_hat M^-1 A_hat^T)^-1 (b_hat - A_hat calR^T(dq_hat) xdd)``, with
    ``A_hat``, ``b_hat`` the relative-kinematics constraint (3.7)/(3.8) at ``r_hat``
    (:func:`coop_pin.model.grasp.relative_constraint_matrix`); with exact grasps it is (3.10).

    Parameters
    ----------
    M : ndarray, shape (6N, 6N)
        Stacked EE inertia, object axes.
    r_hat : ndarray, shape (N, 3); oR_hat : ndarray, shape (N, 3, 3)
    omega : ndarray, shape (3,)
        Object angular velocity, object axes.
    xdd_ee : ndarray, shape (6N,)
        Unconstrained EE accelerations ``[p_dd; w_dot]``, each in its own EE frame.
    """
    r_hat, oR_hat = _check(r_hat, oR_hat)
    A = relative_constraint_matrix(r_hat)
    b = relative_constraint_vector(r_hat, omega)
    xdd = stacked_rotation(oR_hat).T @ np.asarray(xdd_ee, dtype=float)
    Minv_At = np.linalg.solve(M, A.T)
    return A.T @ np.linalg.solve(A @ Minv_At, b - A @ xdd)


def internal_wrench_leak(M, r, oR, r_hat, oR_hat, omega, xdd_ee) -> WrenchLeak:
    """The internal wrenches (4.12) computed from estimates, converted to the EE frames with
    ``dq_hat`` and applied under the true grasp: ``object_wrench`` is their net effect on the
    object (zero with exact grasps, Theorem 2), ``external`` the part leaking out of ``ker G``.

    ``h_int_hat`` of (4.12), like (3.10), are wrenches on the end effectors (``M xdd + h``); the
    object receives ``-h_int_hat``, which is what is split here (as :func:`external_wrench_leak`
    splits the object-side wrenches of (4.13)).

    Parameters as :func:`estimated_internal_wrench`, plus the true ``r`` (N, 3), ``oR`` (N, 3, 3).
    """
    h_hat = estimated_internal_wrench(M, r_hat, oR_hat, omega, xdd_ee)
    return split_wrench(r, oR, -stacked_rotation(oR_hat) @ h_hat)
