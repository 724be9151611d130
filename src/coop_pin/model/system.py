"""The closed chain: N arms rigidly grasping one rigid object (Assumption 2), its kinematics.

The object frame {o} sits at the object's centre of mass along its principal axes. A grasp
is the constant placement ``oMee_i`` of end effector i in {o} (``^o r_i`` and
``^o delta q_i``, (2.29), (2.33)). The object's state is not an independent variable: it
follows from arm 1 and its grasp, ``wMo = wMee_1 oMee_1^-1``.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import pinocchio as pin
from scipy.linalg import block_diag

from coop_pin.model.arm import Arm
from coop_pin.model.errors import InputError, UnreachableGraspError
from coop_pin.model.grasp import grasp_matrix
from coop_pin.model.ik import closure_residual
from coop_pin.model.object_mesh import ObjectMesh
from coop_pin.model.spatial import transport_twist


@dataclass
class RigidObject:
    """The manipulated rigid body.

    Attributes
    ----------
    mass : float
        m_o, kg.
    inertia : ndarray, shape (3, 3)
        I_o about the COM in object axes, kg m^2.
    box : ndarray, shape (3,)
        Box size for display, m (for a mesh: the box about the COM along {o} that holds it).
    mesh : ObjectMesh or None
        The part's surface, drawn instead of the box, and its frame ``oMm``.
    """

    mass: float
    inertia: np.ndarray
    box: np.ndarray = field(default_factory=lambda: np.full(3, 0.1))
    mesh: ObjectMesh | None = None

    def spatial_inertia(self, wRo: np.ndarray) -> np.ndarray:
        """M_o = diag(m_o I_3, wRo I_o wRo^T) of (2.24) in world axes, shape (6, 6)."""
        return spatial_inertia(self.mass, self.inertia, wRo)


def spatial_inertia(mass: float, inertia: np.ndarray, wRo: np.ndarray) -> np.ndarray:
    """M_o = diag(m_o I_3, wRo I_o wRo^T) of (2.24), shape (6, 6): ``mass`` kg, ``inertia`` (3, 3) kg m^2
    at the COM in object axes, ``wRo`` (3, 3) the object's orientation (the identity gives object axes)."""
    M = np.zeros((6, 6))
    M[:3, :3] = mass * np.eye(3)
    M[3:, 3:] = wRo @ inertia @ wRo.T
    return M


class ClosedChain:
    """N arms, one object, N rigid grasps: the kinematics of the closed chain.

    :class:`coop_pin.dynamics.CooperativeSystem` adds the constrained dynamics.

    Parameters
    ----------
    arms : list of Arm
    obj : RigidObject
    grasps : list of pinocchio.SE3
        ``oMee_i``: EE frame i in the object frame.
    name : str
    gravity : array_like, shape (3,)
        World-axes gravity, m/s^2 (the arms carry the same vector).
    """

    def __init__(self, arms, obj, grasps, name="system", gravity=(0.0, 0.0, -9.81)):
        if len(arms) != len(grasps) or len(arms) < 1:
            raise InputError("grasps", len(grasps), f"one grasp per arm, {len(arms)} arms (at least one)")
        self.arms: list[Arm] = list(arms)
        self.object = obj
        self.grasps: list[pin.SE3] = [pin.SE3(g) for g in grasps]
        self.name = name
        self.gravity = np.asarray(gravity, dtype=float)
        self.object_pose0: pin.SE3 | None = None
        self.q0: list[np.ndarray] | None = None
        self.default_task: str | None = None   # a scenario's ``task``: the object task commands run by default

    @property
    def N(self) -> int:
        """Number of arms."""
        return len(self.arms)

    # ------------------------------------------------------------------ object state
    def object_pose(self, q) -> pin.SE3:
        """``wMo`` implied by arm 1 and its grasp."""
        return self.arms[0].ee_pose(q[0]) * self.grasps[0].inverse()

    def object_twist(self, q, v) -> np.ndarray:
        """Object twist ``[p_dot_o; w_o]`` at the COM, world axes, shape (6,), from arm 1 (2.31)."""
        twist_ee = self.arms[0].jacobian(q[0]) @ np.asarray(v[0])
        r1 = self.object_pose(q).rotation @ self.grasps[0].translation
        return transport_twist(twist_ee, -r1)

    def grasp_vectors(self, wMo: pin.SE3) -> np.ndarray:
        """Grasp vectors ``r_i = wRo ^o r_i``, shape (N, 3), world axes (2.30)."""
        return np.array([wMo.rotation @ g.translation for g in self.grasps])

    def grasp_matrix(self, q) -> np.ndarray:
        """G (2.45) at configuration ``q``, shape (6, 6N)."""
        return grasp_matrix(self.grasp_vectors(self.object_pose(q)))

    # ------------------------------------------------------------------ closure
    def closure_residual(self, q, wMo: pin.SE3 | None = None) -> np.ndarray:
        """Closure residual of every EE w.r.t. its grasp ``wMo oMee_i``, shape (N,), m and rad mixed.

        ``||e_i||_2 = ||log6((wMo oMee_i)^-1 wMee_i)||_2`` with e_i the closure error of
        :mod:`coop_pin.model.ik` (world axes); ``wMo`` defaults to arm 1's, which makes entry 0
        zero up to round-off.
        """
        wMo = self.object_pose(q) if wMo is None else wMo
        return np.array([closure_residual(arm.ee_pose(qi), wMo * g) for arm, qi, g in zip(self.arms, q, self.grasps)])

    def close_chain(self, q_guess=None, object_pose: pin.SE3 | None = None, tol=1e-10) -> list[np.ndarray]:
        """Joint configurations that put every EE on its grasp for ``object_pose``.

        Each arm runs :meth:`Arm.inverse_kinematics` (damped least squares within the joint
        limits, seeded restarts; :func:`coop_pin.model.ik.solve_ik`) to a closure residual of
        ``tol / 100``; a residual above ``tol`` (m and rad mixed) is an error.

        Parameters
        ----------
        q_guess : list of ndarray (nq_i,), optional
            Initial guesses; defaults to :attr:`q0` or the arms' neutral configurations.
        object_pose : pinocchio.SE3, optional
            ``wMo``; defaults to :attr:`object_pose0`.

        Raises
        ------
        UnreachableGraspError
            Naming the first arm whose IK residual stays above ``tol``.
        """
        wMo = self.object_pose0 if object_pose is None else object_pose
        if wMo is None:
            raise InputError("object_pose", None, "a pinocchio.SE3 wMo (this system has no object_pose0)")
        guesses = q_guess if q_guess is not None else (self.q0 or [None] * self.N)
        q = []
        for i, (arm, g, q0) in enumerate(zip(self.arms, self.grasps, guesses)):
            res = arm.inverse_kinematics(wMo * g, q0, tol=tol * 1e-2)
            if res.residual > tol:
                raise UnreachableGraspError(i, arm.name, res.residual, tol)
            q.append(res.q)
        return q

    def project_velocity(self, q, v_guess) -> list[np.ndarray]:
        """Joint velocities nearest ``v_guess`` (kinetic-energy metric) that respect the grasps.

        Solves ``min sum (v_i - g_i)^T Lambda_i (v_i - g_i) + (t - t_g)^T M_o (t - t_g)``
        subject to ``J_i v_i = G_i^T t`` (2.31), (2.35), with t the object twist and
        ``t_g`` taken from arm 1's guess: the velocity after a perfectly plastic impact.
        """
        wMo = self.object_pose(q)
        G = grasp_matrix(self.grasp_vectors(wMo))
        Js = [arm.jacobian(qi) for arm, qi in zip(self.arms, q)]
        Ws = [arm.joint_inertia(qi) for arm, qi in zip(self.arms, q)] + [self.object.spatial_inertia(wMo.rotation)]
        C = np.hstack([block_diag(*Js), -G.T])
        x_g = np.concatenate([np.asarray(v, float) for v in v_guess] + [self.object_twist(q, v_guess)])
        W = block_diag(*Ws)
        WinvCt = np.linalg.solve(W, C.T)
        x = x_g - WinvCt @ np.linalg.lstsq(C @ WinvCt, C @ x_g, rcond=None)[0]
        return np.split(x[:-6], np.cumsum([a.nv for a in self.arms])[:-1])
