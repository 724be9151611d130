"""Interaction wrenches by Gauss' principle (2.46)-(2.48): structured O(N) solve and dense references.

With ``A' = [-G^T, I]`` (2.40) the constraint reads ``x_dd_i = G_i^T x_dd_o + b_i`` and the
object receives ``-h_i`` from every end effector (2.42), so (2.46) is

    M_o x_dd_o = h_o^Sigma - sum_i G_i h_i,        M_i x_dd_i = h_i^Sigma + h_i.

Eliminating ``h_i = M_i (G_i^T x_dd_o + b_i) - h_i^Sigma`` leaves one 6x6 SPD system

    (M_o + sum_i G_i M_i G_i^T) x_dd_o = h_o^Sigma + sum_i G_i (h_i^Sigma - M_i b_i),

i.e. a Schur complement of ``A' M'^-1 A'^T = G^T M_o^-1 G + blockdiag(M_i^-1)``: linear in
N, batched over (N, 6, 6) arrays. :func:`interaction_wrenches_dense` (the printed (2.47)
with ``P' = M'^(1/2) (A' M'^(-1/2))^+``) and :func:`interaction_wrenches_lemma1` (the
full-row-rank form of Lemma 1, (3.10)) are the dense references the tests compare with.
"""

from __future__ import annotations

import numpy as np
from scipy.linalg import sqrtm
from scipy.linalg.lapack import dposv

from coop_pin.dynamics.closed_chain_terms import object_terms
from coop_pin.dynamics.records import ConstrainedDynamics, ObjectLevelResult
from coop_pin.dynamics.regularity import check_regular_arms, regular_by_trace_bound
from coop_pin.dynamics.stack import stack_for
from coop_pin.model.grasp import grasp_congruence

_EYE6 = np.eye(6)
_POSV_MAX_N = 4          # measured crossover (2-core x86): posv loop 3.1 vs inv 4.9 us at N = 2, 11.2 vs 10.0 at N = 8


def object_matrix_error(info: int | None = None) -> np.linalg.LinAlgError:
    """The error for an object-level matrix ``M_o + sum G_i M_i G_i^T`` that is not positive
    definite (LAPACK's Cholesky ``info``, where known): one message for every solver of (2.47)."""
    detail = "" if info is None else f" (info {info})"
    return np.linalg.LinAlgError(f"object-level matrix M_o + sum G_i M_i G_i^T is not positive definite{detail}")


def solve_object_level(M_o, h_o_sigma, M, h_sigma, Gb, b) -> ObjectLevelResult:
    """Structured solve of (2.46) under ``A' x_dd' = b'`` (2.39): O(N) in the arm count.

    Parameters
    ----------
    M_o : ndarray, shape (6, 6)        object inertia, world axes (2.24)
    h_o_sigma : ndarray, shape (6,)    object wrench without contact (2.28)
    M : ndarray, shape (N, 6, 6)       EE (virtual or apparent) inertias M_i, SPD
    h_sigma : ndarray, shape (N, 6)    EE wrenches without contact h_i^Sigma (2.20)
    Gb : ndarray, shape (N, 6, 6)      grasp-matrix blocks G_i (2.45)
    b : ndarray, shape (N, 6)          ``b_i`` of (2.41) (plus stabilization terms)

    Returns
    -------
    ObjectLevelResult
    """
    GM = Gb @ M                                            # (N, 6, 6)
    K = M_o + grasp_congruence(Gb, M, GM)                  # M_o + sum G_i M_i G_i^T
    rhs = h_o_sigma + (Gb @ h_sigma[:, :, None] - GM @ b[:, :, None]).sum(axis=0)[:, 0]
    _c, a_o, info = dposv(K, rhs)                         # K is SPD: Cholesky solve
    if info != 0:
        raise object_matrix_error(info)
    a = a_o @ Gb + b                                       # G_i^T x_dd_o + b_i, (N, 6)
    h = (M @ a[:, :, None])[:, :, 0] - h_sigma             # h_i = M_i x_dd_i - h_i^Sigma
    h_o = -(Gb @ h[:, :, None]).sum(axis=0)[:, 0]          # (2.42)-(2.43)
    return ObjectLevelResult(a_o, a, h, h_o, K)


def gauss_dynamics(system, Q, V, T, baumgarte=None, check_regular: bool = True, object_wrench=None,
                   stack=None) -> ConstrainedDynamics:
    """Closed-chain dynamics of real arms by Gauss' principle (2.47), structured solve.

    Each arm enters in the generic form (2.20) with its apparent inertia
    ``M_i = M^Lambda_i = (J_i Lambda_i^-1 J_i^T)^-1`` (2.10) and
    ``h_i^Sigma = M_i (J_i Lambda_i^-1 (tau_i - Gamma_i) + Jdot_i v_i)``, i.e. M_i times the
    free EE acceleration ``a_free_i``. Then ``ddq_i = Lambda_i^-1 (tau_i - Gamma_i + J_i^T h_i)`` (2.4).

    This is :func:`solve_object_level` with ``h_i^Sigma = M_i a_free_i`` substituted, which
    saves products: ``rhs = h_o^Sigma + sum_i G_i M_i (a_free_i - b_i)`` and
    ``h_i = M_i (x_dd_i - a_free_i)``. The arm terms come from one ABA pass (WORLD
    convention, ``Lambda^-1 (tau - Gamma)``), ``computeMinverse`` on that pass and one
    kinematics pass (:meth:`ArmStack.task_space`).

    Parameters
    ----------
    system : CooperativeSystem
    Q, V, T : ndarray, shape (sum nv,)   stacked joint positions, velocities, torques
    baumgarte : (alpha, beta) or None
    check_regular : bool
        Raise :class:`~coop_pin.model.arm.SingularPoseError` if an arm is singular, decided by the
        trace bound of :mod:`.regularity` on the M_i computed here and, only where that is
        inconclusive, by the exact test.
    object_wrench : ndarray, shape (6,) or None
        External wrench ``h_tilde_o`` on the object, ``[f; t]`` at the COM, world axes (2.28).
    stack : ArmStack, optional
        ``stack_for(system)``, if the caller has it already.
    """
    stack = stack_for(system) if stack is None else stack
    J, Linv, ddq_free, a_free = stack.task_space(Q, V, T)
    obj = object_terms(system, stack, baumgarte, J, V, object_wrench)
    LinvJT = Linv @ J.mT                                         # (N, n, 6)
    M = _apparent_inertias(system, stack, J, Linv, J @ LinvJT, check_regular)
    Gb = obj.Gb
    GM = Gb @ M
    K = grasp_congruence(Gb, M, GM)
    K += obj.M_o                                                 # M_o + sum G_i M_i G_i^T
    rhs = np.add.reduce(GM @ (a_free - obj.b)[:, :, None], axis=0)[:, 0]
    rhs += obj.h_o_sigma
    _c, a_o, info = dposv(K, rhs)
    if info != 0:
        raise object_matrix_error(info)
    a = a_o @ Gb + obj.b                                         # x_dd_i = G_i^T x_dd_o + b_i
    h = (M @ (a - a_free)[:, :, None])[:, :, 0]                  # h_i = M_i x_dd_i - h_i^Sigma
    ddq = ddq_free + (LinvJT @ h[:, :, None])[:, :, 0]
    return ConstrainedDynamics(
        ddq=list(ddq) if stack.uniform else [ddq[i, :k] for i, k in enumerate(stack.nv)],
        object_acceleration=a_o,
        wrenches=h,
        object_wrench=obj.M_o @ a_o - obj.h_o_sigma,
        ee_accelerations=a,
        method="gauss",
        object_matrix=K,
    )


def _apparent_inertias(system, stack, J, Linv, C, check_regular: bool) -> np.ndarray:
    """``M^Lambda_i = C_i^-1`` (2.10), shape (N, 6, 6); with ``check_regular`` raise
    :class:`~coop_pin.model.arm.SingularPoseError` at singular poses (:mod:`.regularity`)."""
    try:
        M = _inverse_spd(C)
    except np.linalg.LinAlgError:
        if check_regular:
            check_regular_arms(system, J)
        raise
    if check_regular and not regular_by_trace_bound(stack, M, Linv):
        check_regular_arms(system, J)
    return M


def _inverse_spd(C) -> np.ndarray:
    """``C_i^-1`` for SPD (N, 6, 6) ``C``: per-block Cholesky solves (LAPACK ``dposv``) up to
    :data:`_POSV_MAX_N` blocks, where they beat the batched ``np.linalg.inv`` (its fixed cost is
    ~5 us at N = 2); beyond that, or if a block is not positive definite, ``np.linalg.inv``."""
    if len(C) <= _POSV_MAX_N:
        M = np.empty_like(C)
        for i, Ci in enumerate(C):
            _c, M[i], info = dposv(Ci, _EYE6)
            if info != 0:
                break
        else:
            return M
    return np.linalg.inv(C)


def interaction_wrenches_dense(M_prime, h_sigma_prime, A_prime, b_prime) -> np.ndarray:
    """``h' = P' (b' - A' M'^-1 h'^Sigma)`` with ``P' = M'^(1/2) (A' M'^(-1/2))^+``, eq. (2.47).

    The printed formula, evaluated densely (matrix square root and Moore-Penrose inverse):
    the reference for tests, O(N^3).

    Parameters
    ----------
    M_prime : ndarray, shape (m, m)     stacked inertia M' (2.46), SPD
    h_sigma_prime : ndarray, shape (m,)
    A_prime : ndarray, shape (c, m)     constraint matrix (2.40)
    b_prime : ndarray, shape (c,)       constraint vector (2.41)

    Returns
    -------
    ndarray, shape (m,)
        ``h' = (h_o, h_1, ..., h_N)``.
    """
    M_half = np.real(sqrtm(M_prime))
    M_half = 0.5 * (M_half + M_half.T)
    M_minus_half = np.linalg.inv(M_half)
    P = M_half @ np.linalg.pinv(A_prime @ M_minus_half, rcond=1e-13)
    return P @ (b_prime - A_prime @ np.linalg.solve(M_prime, h_sigma_prime))


def interaction_wrenches_lemma1(M_prime, h_sigma_prime, A_prime, b_prime) -> np.ndarray:
    """``h' = A'^T (A' M'^-1 A'^T)^-1 (b' - A' M'^-1 h'^Sigma)``: (2.47) for full-row-rank A'.

    The closed form of Lemma 1 (3.10) applied to the augmented system of chapter 2.
    Same parameters and result as :func:`interaction_wrenches_dense`.
    """
    Minv_At = np.linalg.solve(M_prime, A_prime.T)
    y = np.linalg.solve(A_prime @ Minv_At, b_prime - A_prime @ np.linalg.solve(M_prime, h_sigma_prime))
    return A_prime.T @ y
