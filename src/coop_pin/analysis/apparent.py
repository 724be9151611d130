"""Apparent object dynamics of Theorem 5: inertia M (3.36), damping D (3.37), stiffness K
(3.39), the nonlinear spring wrench h_o^K (3.38), its potential (3.47) and the
Coriolis-centrifugal matrix C (3.40) of impedance-controlled end effectors holding an object.

All quantities are in world axes about the object COM; twists ``[v; w]``, wrenches ``[f; t]``.
``r`` (N, 3) holds the grasp vectors ``r_i = wRo ^o r_i``. Each term is the sum over the end
effectors of the congruence ``G_i X_i G_i^T`` with ``G_i = [[I, 0], [S(r_i), I]]`` (2.45) and
``X_i`` = diag(m_i I, J_i), diag(d_i I, delta_i I) or diag(k_i I, kappa_i I) ((2.13)-(2.15)),
because the twist of EE i is ``G_i^T xdot_o`` (2.31), (2.35). (3.36) and (3.37) are that sum
as printed; (3.39) is not (docs/errata.md): its (1,2) block is ``sum k_i S(r_i)^T``, not 0, and
its (2,1) block ``sum k_i S(r_i)``, not ``sum S(r_i)^T k_i``, so K is symmetric.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from coop_pin.model import checks as check
from coop_pin.model.grasp import grasp_blocks, grasp_congruence
from coop_pin.model.spatial import quat_wxyz, skew


@dataclass(frozen=True)
class ApparentDynamics:
    """``M xdd_o + D xd_o + K dx_o = h_tilde_o`` linearized about an equilibrium, (3.83).

    Attributes
    ----------
    M, D, K : ndarray, shape (6, 6)
        Apparent inertia (kg, kg m, kg m^2), damping and stiffness, world axes about the COM.
    """

    M: np.ndarray
    D: np.ndarray
    K: np.ndarray


def _congruence_sum(r: np.ndarray, lin: np.ndarray, rot: np.ndarray) -> np.ndarray:
    """``sum_i G_i diag(lin_i I, rot_i) G_i^T`` with rot (N, 3, 3), shape (6, 6)."""
    X = np.zeros((len(r), 6, 6))
    X[:, :3, :3] = lin[:, None, None] * np.eye(3)
    X[:, 3:, 3:] = rot
    return grasp_congruence(grasp_blocks(r), X)


def apparent_dynamics(r, m, J, d, delta, k, kappa, m_o, J_o) -> ApparentDynamics:
    """Apparent inertia (3.36), damping (3.37) and stiffness (3.39, corrected) of Theorem 5.

    Parameters
    ----------
    r : ndarray, shape (N, 3)
        Grasp vectors, world axes, m.
    m, d, k : ndarray, shape (N,)
        Translational impedance mass (kg), damping (N s/m), stiffness (N/m) of each EE.
    J : ndarray, shape (N, 3, 3)
        Rotational impedance inertias (world axes, kg m^2), symmetric positive definite.
    delta, kappa : ndarray, shape (N,)
        Rotational damping (N m s/rad) and stiffness (N m/rad).
    m_o : float
        Object mass, kg.
    J_o : ndarray, shape (3, 3)
        Object inertia about its COM in world axes, kg m^2 (positive semi-definite).

    Returns
    -------
    ApparentDynamics
        ``M = M_o + sum G_i M_i G_i^T``, ``D = sum G_i D_i G_i^T``, ``K = sum G_i K_i G_i^T``
        (the Hessian of (3.47) at the unloaded equilibrium).
    """
    r = check.grasp_vectors(r)
    N = len(r)
    m, d, k = (check.positive(n, v, N) for n, v in (("m", m), ("d", d), ("k", k)))
    delta, kappa = check.positive("delta", delta, N), check.positive("kappa", kappa, N)
    J = check.spd("J", J, N, 3)
    m_o = float(check.positive("m_o", m_o))
    J_o = check.array("J_o", J_o, (3, 3))
    eye = np.tile(np.eye(3), (N, 1, 1))
    M = _congruence_sum(r, m, J)
    M[:3, :3] += m_o * np.eye(3)
    M[3:, 3:] += J_o
    D = _congruence_sum(r, d, delta[:, None, None] * eye)
    K = _congruence_sum(r, k, kappa[:, None, None] * eye)
    return ApparentDynamics(M, D, K)


def _spring_errors(wMo: pin.SE3, wMo_eq: pin.SE3, o_r: np.ndarray):
    """Grasp-point offsets dp_i (N, 3) and the relative rotation quaternion (eta, eps)."""
    dp = (wMo.translation + o_r @ wMo.rotation.T) - (wMo_eq.translation + o_r @ wMo_eq.rotation.T)
    return dp, quat_wxyz(wMo.rotation @ wMo_eq.rotation.T)  # (3.46): Delta q_i = Delta q_o


def stiffness_wrench(wMo: pin.SE3, wMo_eq: pin.SE3, o_r, k, kappa) -> np.ndarray:
    """Nonlinear restoring wrench ``h_o^K = sum_i G_i h_i^K(x_i, x_i^d)`` about the COM, (3.38).

    ``h_i^K = [k_i dp_i; 2 kappa_i d_eta d_eps]`` is the geometrically consistent spring
    (2.16) of EE i, whose rest pose is the grasp pose at the equilibrium ``wMo_eq`` (3.45); the
    object feels ``-h_o^K``. Unlike the printed (3.38), the force includes the grasp points'
    displacement by the rotation (``dp_i = dp_o + (R - R_eq) ^o r_i``) and the torque is
    ``+S(r_i) f_i`` (docs/errata.md).

    Parameters
    ----------
    wMo, wMo_eq : pinocchio.SE3
        Object pose and equilibrium pose in the world.
    o_r : ndarray, shape (N, 3)
        Grasp vectors in object axes, m.
    k, kappa : ndarray, shape (N,)
        Spring stiffnesses, N/m and N m/rad.

    Returns
    -------
    ndarray, shape (6,)
        ``[f; t]`` in world axes about the COM, N and N m.
    """
    o_r = check.grasp_vectors(o_r)
    k, kappa = check.positive("k", k, len(o_r)), check.positive("kappa", kappa, len(o_r))
    dp, dq = _spring_errors(wMo, wMo_eq, o_r)
    f = k[:, None] * dp
    r = o_r @ wMo.rotation.T
    t = np.cross(r, f).sum(0) + 2.0 * kappa.sum() * dq[0] * dq[1:]
    return np.concatenate([f.sum(0), t])


def spring_potential(wMo: pin.SE3, wMo_eq: pin.SE3, o_r, k, kappa) -> float:
    """Elastic energy ``sum_i 1/2 k_i |dp_i|^2 + 2 kappa_i |d_eps|^2`` of (3.47)/(3.63), J."""
    o_r = check.grasp_vectors(o_r)
    k, kappa = check.positive("k", k, len(o_r)), check.positive("kappa", kappa, len(o_r))
    dp, dq = _spring_errors(wMo, wMo_eq, o_r)
    return float(0.5 * k @ np.sum(dp**2, axis=1) + 2.0 * kappa.sum() * dq[1:] @ dq[1:])


def coriolis_matrix(r, m, J_o, omega) -> np.ndarray:
    """Coriolis-centrifugal matrix C of the apparent dynamics (3.35), replacing (3.40).

    ``C = diag(0, S(w) J_o) + sum_i m_i [[0, S(rdot_i)^T], [0, S(r_i) S(rdot_i)^T]]`` with
    ``rdot_i = w x r_i``. ``C xd_o`` is the velocity-dependent wrench of the object (2.26) plus
    the centripetal terms ``G_i M_i [w x (w x r_i); 0]`` of the EE masses, and
    ``Mdot - 2 C`` is skew-symmetric. The EE rotational inertias are constant in world axes
    (2.11), so they add no gyroscopic term.

    Parameters
    ----------
    r : ndarray, shape (N, 3)
        Grasp vectors, world axes, m.
    m : ndarray, shape (N,)
        EE impedance masses, kg.
    J_o : ndarray, shape (3, 3)
        Object inertia, world axes, kg m^2.
    omega : ndarray, shape (3,)
        Object angular velocity, world axes, rad/s.

    Returns
    -------
    ndarray, shape (6, 6)
    """
    r = check.grasp_vectors(r)
    m = check.positive("m", m, len(r))
    w = check.array("omega", omega, (3,))
    S, S_dot = skew(r), skew(np.cross(w, r))
    C = np.zeros((6, 6))
    C[3:, 3:] = skew(w) @ check.array("J_o", J_o, (3, 3))
    C[:3, 3:] = np.einsum("i,iba->ab", m, S_dot)
    C[3:, 3:] += np.einsum("i,iab,icb->ac", m, S, S_dot)
    return C


def commutation_residual(dyn: ApparentDynamics) -> float:
    """Relative size of ``D M^-1 K - K M^-1 D`` (Theorem 7's proof assumes it is 0).

    Returns ``|D M^-1 K - K M^-1 D| / |D M^-1 K|`` in the spectral norm: 0 when the
    linearization (3.83) decouples into six modes by one real congruence [74].
    """
    DMK = dyn.D @ np.linalg.solve(dyn.M, dyn.K)
    return float(np.linalg.norm(DMK - DMK.T, 2) / np.linalg.norm(DMK, 2))  # (D M^-1 K)^T = K M^-1 D
