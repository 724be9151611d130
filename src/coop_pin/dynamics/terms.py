"""Everything the closed-chain solvers need at one state ``(q, v)``, computed once.

The object state is implicit (DESIGN.md): ``wMo = wMee_1 oMee_1^-1`` and its twist follow
from arm 1. Grasp vectors are the grasp-implied ``r_i = wRo ^o r_i`` (2.30), so for arm 1
the constraint holds by construction and for arms i >= 2 any drift shows up as a closure
error that the Baumgarte terms act on.

Per-arm joint-space arrays are stacked and padded to the largest ``nv`` (identity inertia,
zero Jacobian columns on the padding), which keeps every solve batched and exact.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from ..grasp import constraint_vector
from ..spatial import skew


@dataclass
class ChainTerms:
    """Stacked task- and joint-space terms of N arms and the object (world axes).

    Attributes
    ----------
    nv : list of int                 joint count per arm
    J : ndarray, shape (N, 6, n)     EE Jacobians (2.3), padded to n = max nv
    bias : ndarray, shape (N, 6)     ``Jdot_i v_i`` classical
    Lambda : ndarray, shape (N, n, n)  joint inertias (2.4), identity on the padding
    Gamma : ndarray, shape (N, n)    Coriolis + gravity torques (2.4)
    wMo : pinocchio.SE3              object pose from arm 1
    twist_o : ndarray, shape (6,)    object twist ``[p_dot_o; w_o]`` at the COM
    r : ndarray, shape (N, 3)        grasp vectors (2.30)
    Gb : ndarray, shape (N, 6, 6)    grasp-matrix blocks ``G_i = [[I, 0], [S(r_i), I]]`` (2.45)
    b : ndarray, shape (N, 6)        right side of ``x_dd_i = G_i^T x_dd_o + b_i`` (2.41),
                                     including Baumgarte terms when requested
    M_o : ndarray, shape (6, 6)      object inertia (2.24), world axes
    h_o_sigma : ndarray, shape (6,)  ``-C_o x_dot_o - h_g`` (2.26), (2.28)
    """

    nv: list
    J: np.ndarray
    bias: np.ndarray
    Lambda: np.ndarray
    Gamma: np.ndarray
    wMo: pin.SE3
    twist_o: np.ndarray
    r: np.ndarray
    Gb: np.ndarray
    b: np.ndarray
    M_o: np.ndarray
    h_o_sigma: np.ndarray

    @property
    def N(self) -> int:
        return len(self.nv)


def grasp_blocks(r: np.ndarray) -> np.ndarray:
    """Blocks ``G_i = [[I, 0], [S(r_i), I]]`` of the grasp matrix (2.45), shape (N, 6, 6)."""
    G = np.zeros((len(r), 6, 6))
    G[:, :3, :3] = G[:, 3:, 3:] = np.eye(3)
    G[:, 3:, :3] = skew(r)
    return G


def object_bias_wrench(mass: float, inertia_world: np.ndarray, omega: np.ndarray, gravity) -> np.ndarray:
    """``h_o^Sigma = -C_o x_dot_o - h_g = [m g; -w x (I w)]`` of (2.26), (2.28), world axes."""
    return np.concatenate([mass * np.asarray(gravity, float), -np.cross(omega, inertia_world @ omega)])


def chain_terms(system, q, v, baumgarte=None) -> ChainTerms:
    """Evaluate :class:`ChainTerms` of ``system`` at joint state ``(q, v)``.

    Parameters
    ----------
    system : CooperativeSystem
    q, v : list of ndarray, shape (nv_i,)
    baumgarte : (alpha, beta) or None
        If given, ``b_i -= alpha e_dot_i + beta e_i`` with the closure error e_i of arm i
        w.r.t. ``wMo oMee_i`` (see :func:`closure_errors`): the stabilized constraint is
        ``e_dd + alpha e_dot + beta e = 0``.
    """
    arms, N = system.arms, system.N
    nv = [a.nv for a in arms]
    n = max(nv)
    J, Lam, Gam, bias = np.zeros((N, 6, n)), np.tile(np.eye(n), (N, 1, 1)), np.zeros((N, n)), np.zeros((N, 6))
    for i, (arm, qi, vi) in enumerate(zip(arms, q, v)):
        t = arm.terms(qi, vi)
        k = nv[i]
        J[i, :, :k], Lam[i, :k, :k], Gam[i, :k], bias[i] = t.J, t.Lambda, t.Gamma, t.bias
    wMo = system.object_pose(q)
    twist_ee1 = J[0, :, :nv[0]] @ np.asarray(v[0], float)
    r = system.grasp_vectors(wMo)
    w = twist_ee1[3:]
    twist_o = np.concatenate([twist_ee1[:3] - np.cross(w, r[0]), w])
    b = constraint_vector(r, w).reshape(N, 6)
    if baumgarte is not None:
        e, e_dot = closure_errors(system, q, J, v, wMo, twist_o, r)
        b -= baumgarte[0] * e_dot + baumgarte[1] * e
    obj = system.object
    M_o = obj.spatial_inertia(wMo.rotation)
    h_o_sigma = object_bias_wrench(obj.mass, M_o[3:, 3:], w, system.gravity)
    return ChainTerms(nv, J, bias, Lam, Gam, wMo, twist_o, r, grasp_blocks(r), b, M_o, h_o_sigma)


def closure_errors(system, q, J, v, wMo, twist_o, r):
    """Pose and velocity closure errors of every EE w.r.t. its grasp on the object of arm 1.

    ``e_i = [p_i - (p_o + r_i); log3(R_i R_des,i^T)]`` and
    ``e_dot_i = J_i v_i - G_i^T x_dot_o``, world axes, shape (N, 6) each (row 0 is zero up to
    round-off since the object follows from arm 1).
    """
    N = system.N
    e, e_dot = np.zeros((N, 6)), np.zeros((N, 6))
    for i, (arm, qi, g) in enumerate(zip(system.arms, q, system.grasps)):
        wMee, wMdes = arm.ee_pose(qi), wMo * g
        e[i, :3] = wMee.translation - wMdes.translation
        e[i, 3:] = pin.log3(wMee.rotation @ wMdes.rotation.T)
        twist = J[i, :, :arm.nv] @ np.asarray(v[i], float)
        e_dot[i, :3] = twist[:3] - twist_o[:3] - np.cross(twist_o[3:], r[i])
        e_dot[i, 3:] = twist[3:] - twist_o[3:]
    return e, e_dot
