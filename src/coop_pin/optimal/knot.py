"""What the planner's costs read at one knot: the chain's kinematics, the dynamics, and on
request their derivatives with respect to the stacked state ``x = [q; v]`` and torques ``u``.

Frames: world axes, twists ``[v; w]`` at the stated point, wrenches ``[f; t]`` at the EE origin
(docs/conventions.md). Angular derivatives are world-axes rotation increments ``d theta``
(``dR = S(d theta) R``).
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from coop_pin.dynamics.solve import stacked_dynamics
from coop_pin.model.grasp import grasp_matrix
from coop_pin.optimal.derivatives import dynamics_derivatives

LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED


class Knot:
    """The chain at one knot ``(x, u)``; ``u`` is None at the terminal knot.

    Attributes
    ----------
    x : ndarray, shape (2 nv,)                 the stacked state [q; v]
    q, v : list of ndarray, shape (nv_i,)      per arm
    ee : list of pinocchio.SE3                 ``wMee_i``
    J : list of ndarray, shape (6, nv_i)       EE Jacobians, world axes at the EE origin (2.3)
    wMo : pinocchio.SE3                        object pose from arm 1 and its grasp
    r : ndarray, shape (N, 3)                  grasp vectors ``r_i = p_i - p_o``, world axes (2.30)
    G : ndarray, shape (6, 6N)                 grasp matrix (2.45)
    h : ndarray, shape (6N,) or None           ``[f_1; t_1; ...]`` on the end effectors (2.47)
    ddq : ndarray, shape (nv,) or None
    cols : list of slice                       arm i's columns in a (., nv) Jacobian
    """

    def __init__(self, system, x, u, baumgarte, cols=None):
        self.system, self.baumgarte = system, baumgarte
        self.cols = arm_columns(system) if cols is None else cols
        nv = self.nv = self.cols[-1].stop
        self.x = np.array(x)
        self.Q, self.V = self.x[:nv], self.x[nv:]
        self.q = [self.Q[c] for c in self.cols]
        self.v = [self.V[c] for c in self.cols]
        self.ee, self.J = [], []
        for arm, qi in zip(system.arms, self.q):
            pin.computeJointJacobians(arm.model, arm.data, qi)
            self.ee.append(pin.updateFramePlacement(arm.model, arm.data, arm.ee_id).copy())
            self.J.append(pin.getFrameJacobian(arm.model, arm.data, arm.ee_id, LWA).copy())
        self.wMo = self.ee[0] * system.grasps[0].inverse()
        self.r = np.array([self.wMo.rotation @ g.translation for g in system.grasps])
        self.G = grasp_matrix(self.r)
        self.u = None if u is None else np.array(u)
        self.h = self.ddq = self.derivatives = None
        if u is not None:
            d = stacked_dynamics(system, self.Q, self.V, self.u, "gauss", baumgarte, True, None)
            self.ddq, self.h = np.concatenate(d.ddq), d.wrenches.ravel()

    # ------------------------------------------------------------------ object
    @property
    def object_twist(self) -> np.ndarray:
        """``[p_dot_o; w_o]`` at the COM, world axes (2.31), from arm 1."""
        t1 = self.J[0] @ self.v[0]
        return np.concatenate((t1[:3] + np.cross(self.r[0], t1[3:]), t1[3:]))

    def object_position_jacobian(self) -> np.ndarray:
        """``d p_o / d q``, shape (3, nv): ``J_1v + S(r_1) J_1w`` in arm 1's columns."""
        out = np.zeros((3, self.nv))
        out[:, self.cols[0]] = self.J[0][:3] + pin.skew(self.r[0]) @ self.J[0][3:]
        return out

    def rotation_jacobian(self, i: int) -> np.ndarray:
        """``d theta_i / d q``, shape (3, nv): EE i's (and for i = 0 the object's) rotation."""
        out = np.zeros((3, self.nv))
        out[:, self.cols[i]] = self.J[i][3:]
        return out

    def object_twist_jacobians(self) -> tuple[np.ndarray, np.ndarray]:
        """``d t_o / d q`` and ``d t_o / d v``, shape (6, nv) each, of :attr:`object_twist`.

        ``t_o = [v_1 + S(r_1) w_1; w_1]`` with ``d r_1 = -S(r_1) d theta_1``; ``d v_1 / d q`` and
        ``d w_1 / d q`` from Pinocchio's ``getFrameVelocityDerivatives`` in world axes."""
        arm, S = self.system.arms[0], pin.skew
        pin.computeForwardKinematicsDerivatives(arm.model, arm.data, self.q[0], self.v[0], np.zeros(arm.nv))
        dt_dq1, dt_dv1 = pin.getFrameVelocityDerivatives(arm.model, arm.data, arm.ee_id, LWA)
        w = self.J[0][3:] @ self.v[0]
        Sr = S(self.r[0])
        dq, dv = np.zeros((6, self.nv)), np.zeros((6, self.nv))
        c = self.cols[0]
        dq[:3, c] = dt_dq1[:3] + S(w) @ self.J[0][:3] + Sr @ dt_dq1[3:] + S(w) @ Sr @ self.J[0][3:]
        dq[3:, c] = dt_dq1[3:]
        dv[:3, c] = dt_dv1[:3] + Sr @ dt_dv1[3:]
        dv[3:, c] = dt_dv1[3:]
        return dq, dv

    # ------------------------------------------------------------------ dynamics
    def differentiate(self):
        """The dynamics' Jacobians at this knot (:func:`~coop_pin.optimal.derivatives.dynamics_derivatives`),
        computed once."""
        if self.derivatives is None:
            self.derivatives = dynamics_derivatives(self.system, self.Q, self.V, self.u, self.baumgarte)
        return self.derivatives


def arm_columns(system) -> list[slice]:
    """Arm i's columns in the stacked joint vectors, one slice per arm."""
    ends = np.cumsum([0] + [arm.nv for arm in system.arms]).tolist()
    return [slice(a, b) for a, b in zip(ends[:-1], ends[1:])]
