"""Everything the closed-chain solvers need at one state, computed once per call.

The object state is implicit (docs/architecture.md, the closed chain): ``wMo = wMee_1 oMee_1^-1`` and its twist follow
from arm 1. Grasp vectors are the grasp-implied ``r_i = wRo ^o r_i`` (2.30), so for arm 1
the constraint holds by construction and for arms i >= 2 any drift shows up as a closure
error that the Baumgarte terms act on.

Per-arm joint-space arrays are stacked and padded to the largest ``nv`` (zero Jacobian
columns on the padding), which keeps every solve batched and exact.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from coop_pin.dynamics.stack import stack_for
from coop_pin.model.grasp import grasp_blocks_and_bias, grasp_twists
from coop_pin.model.ik import closure_error
from coop_pin.model.spatial import cross


@dataclass
class ObjectTerms:
    """Object-side quantities, world axes.

    Attributes
    ----------
    wMo : pinocchio.SE3              object pose from arm 1
    twist_o : ndarray, shape (6,)    object twist ``[p_dot_o; w_o]`` at the COM
    r : ndarray, shape (N, 3)        grasp vectors (2.30)
    Gb : ndarray, shape (N, 6, 6)    grasp-matrix blocks ``G_i = [[I, 0], [S(r_i), I]]`` (2.45)
    b : ndarray, shape (N, 6)        right side of ``x_dd_i = G_i^T x_dd_o + b_i`` (2.41),
                                     including Baumgarte terms when requested
    M_o : ndarray, shape (6, 6)      object inertia (2.24)
    h_o_sigma : ndarray, shape (6,)  ``h_tilde_o - C_o x_dot_o - h_g`` (2.26), (2.28): the
                                     external object wrench (zero unless given) plus gravity
                                     and gyroscopic terms
    """

    wMo: pin.SE3
    twist_o: np.ndarray
    r: np.ndarray
    Gb: np.ndarray
    b: np.ndarray
    M_o: np.ndarray
    h_o_sigma: np.ndarray


@dataclass
class ChainTerms(ObjectTerms):
    """Object terms plus the stacked joint-space terms of the arms (KKT path).

    Attributes
    ----------
    nv : list of int                 joint count per arm
    J : ndarray, shape (N, 6, n)     EE Jacobians (2.3), padded to n = max nv
    bias : ndarray, shape (N, 6)     ``Jdot_i v_i`` classical
    Lambda : ndarray, shape (N, n, n)  joint inertias (2.4), identity on the padding
    Gamma : ndarray, shape (N, n)    Coriolis + gravity torques (2.4)
    """

    nv: list = None
    J: np.ndarray = None
    bias: np.ndarray = None
    Lambda: np.ndarray = None
    Gamma: np.ndarray = None

    @property
    def N(self) -> int:
        return len(self.nv)


def object_bias_wrench(mass: float, inertia_world: np.ndarray, omega: np.ndarray, gravity) -> np.ndarray:
    """``h_o^Sigma = -C_o x_dot_o - h_g = [m g; -w x (I w)]`` of (2.26), (2.28), world axes."""
    h = np.empty(6)
    h[:3] = mass * np.asarray(gravity, float)
    h[3:] = -cross(omega, inertia_world @ omega)
    return h


def object_terms(system, stack, baumgarte=None, J=None, V=None, object_wrench=None) -> ObjectTerms:
    """Object terms from the last evaluation of ``stack`` (EE 1 pose and twist).

    With ``baumgarte = (alpha, beta)``: ``b_i -= alpha e_dot_i + beta e_i`` with the closure
    error of EE i w.r.t. ``wMo oMee_i`` (:func:`closure_errors`), so that the constraint reads
    ``e_dd + alpha e_dot + beta e = 0`` to first order in e; needs ``J`` (N, 6, n) and stacked ``V``.
    ``object_wrench`` ((6,) or None, checked by the caller) is ``h_tilde_o`` of (2.28).
    """
    wMo, twist_o = stack.object_placement_and_twist()             # from arm 1 and its grasp
    R = wMo.rotation
    r = stack.grasp_points @ R.T                                  # r_i = wRo ^o r_i (2.30)
    w = twist_o[3:]
    Sw = pin.skew(w)
    Gb, b = grasp_blocks_and_bias(r, Sw)                          # G_i (2.45), S(w) S(w) r_i (2.41)
    if baumgarte is not None:
        e, e_dot = closure_errors(system, stack, J, V, wMo, twist_o, r)
        b -= baumgarte[0] * e_dot + baumgarte[1] * e
    M_o = stack.object_inertia.copy()                             # diag(m I, wRo I_o wRo^T) (2.24)
    I_w = R @ system.object.inertia @ R.T
    M_o[3:, 3:] = I_w
    h_o_sigma = stack.object_weight.copy()                        # [m g; -w x (I w)] (2.26), (2.28)
    h_o_sigma[3:] = (I_w @ w) @ Sw                                # y S(w) = S(w)^T y = -w x y
    if object_wrench is not None:
        h_o_sigma += object_wrench
    return ObjectTerms(wMo, twist_o, r, Gb, b, M_o, h_o_sigma)


def closure_errors(system, stack, J, V, wMo, twist_o, r):
    """Pose and velocity closure errors of every EE w.r.t. its grasp on the object of arm 1.

    ``e_i`` is :func:`coop_pin.model.ik.closure_error` of ``wMee_i`` w.r.t. ``wMo oMee_i``
    (world axes, [m; rad]; ``[p_i - p_des,i; log3(R_i R_des,i^T)]`` to first order) and
    ``e_dot_i = J_i v_i - G_i^T x_dot_o`` (:func:`coop_pin.model.grasp.grasp_twists`), its rate
    to first order; shape (N, 6) each. Row 0 is zero up to round-off since the object follows
    from arm 1.
    """
    e = np.array([closure_error(stack.ee_placement(i), wMo * g) for i, g in enumerate(system.grasps)])
    twists = np.array([J[i, :, :s.stop - s.start] @ V[s] for i, s in enumerate(stack.slices)])
    return e, twists - grasp_twists(r, twist_o)


def chain_terms(system, Q, V, baumgarte=None, object_wrench=None) -> ChainTerms:
    """Joint-space terms (KKT path) and object terms at stacked ``(Q, V)``, shape (sum nv,) each;
    ``object_wrench`` as in :func:`object_terms`."""
    stack = stack_for(system)
    J, bias, Lam, Gam = stack.joint_space(np.asarray(Q, float), np.asarray(V, float))
    obj = object_terms(system, stack, baumgarte, J, V, object_wrench)
    return ChainTerms(**vars(obj), nv=stack.nv, J=J, bias=bias, Lambda=Lam, Gamma=Gam)
