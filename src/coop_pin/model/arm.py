"""One robot arm: a Pinocchio model, its base placement in the world, and its end-effector frame.

Every task-space quantity of thesis section 2.1 is returned in **world axes at the
end-effector frame origin** (Pinocchio's LOCAL_WORLD_ALIGNED, rotated by the base
orientation), twists ``[v; w]``, wrenches ``[f; t]``. Gravity is given in world axes and
rotated into the base frame, so a tilted or upside-down base is handled.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from coop_pin.model import robots
from coop_pin.model.errors import SingularPoseError

GRAVITY = np.array([0.0, 0.0, -9.81])
LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED


@dataclass
class IKResult:
    """Result of :meth:`Arm.inverse_kinematics`.

    Attributes
    ----------
    q : ndarray, shape (nq,)
    residual : float
        ``||log6(oMdes^-1 oMee)||`` at ``q`` (m and rad mixed).
    iterations : int
    success : bool
    """

    q: np.ndarray
    residual: float
    iterations: int
    success: bool


@dataclass
class ArmTerms:
    """All section-2.1 quantities at one state ``(q, v)``, world axes at the EE origin.

    Attributes
    ----------
    J : ndarray, shape (6, n)       geometric Jacobian, [v; w] of the EE origin, (2.3)
    bias : ndarray, shape (6,)      Jdot qdot, classical EE acceleration at zero ddq
    Lambda : ndarray, shape (n, n)  joint-space inertia (2.4), symmetric
    Gamma : ndarray, shape (n,)     Coriolis, centrifugal and gravity torques (2.4)
    """

    J: np.ndarray
    bias: np.ndarray
    Lambda: np.ndarray
    Gamma: np.ndarray


class Arm:
    """A 7-DoF (or any fixed-base) arm with a base placement in the world and an EE frame.

    Parameters
    ----------
    model : pinocchio.Model
        The arm in its own base frame.
    base : pinocchio.SE3
        Placement of the base in the world, ``wMb``.
    ee_frame : str
        Name of the end-effector frame in ``model``.
    gravity : array_like, shape (3,)
        Gravity in world axes, m/s^2.
    name : str
        Label used in messages.
    singular_tol : float
        Smallest admissible sigma_min(J) for undamped task-space inverses.
    visual_model : pinocchio.GeometryModel, optional
        For display; loaded on demand for registry arms.
    """

    def __init__(self, model, base=None, ee_frame=None, gravity=GRAVITY, name="arm", singular_tol=1e-3,
                 visual_model=None):
        self.model = model
        self.base = pin.SE3.Identity() if base is None else pin.SE3(base)
        if ee_frame is None or not model.existFrame(ee_frame):
            known = [f.name for f in model.frames]
            raise ValueError(f"end-effector frame {ee_frame!r} is not in model {name!r}; frames: {known}")
        self.ee_frame = ee_frame
        self.ee_id = model.getFrameId(ee_frame)
        self.name = name
        self.singular_tol = float(singular_tol)
        self._R6 = np.kron(np.eye(2), self.base.rotation)
        self.gravity = np.asarray(gravity, dtype=float)
        model.gravity = pin.Motion(self.base.rotation.T @ self.gravity, np.zeros(3))
        self.data = model.createData()
        self._visual_model = visual_model
        self._robot = None

    # ------------------------------------------------------------------ construction
    @classmethod
    def from_robot(cls, name: str, base=None, ee_frame: str | None = None, **kwargs) -> "Arm":
        """Arm ``name`` of the registry (:data:`coop_pin.model.robots.ROBOTS`) at placement ``base``.

        For Baxter arms ``base`` places the arm's mount (``*_arm_mount``), not Baxter's pelvis.
        """
        spec = robots.spec(name)
        arm = cls(robots.load_robot(name).model, base, ee_frame or spec.ee_frame, name=name, **kwargs)
        arm._robot = name
        return arm

    @classmethod
    def from_urdf(cls, path, arm_joints, ee_frame: str, base=None, mount_frame=None, **kwargs) -> "Arm":
        """Arm from any URDF: joints not in ``arm_joints`` are locked at neutral."""
        loaded = robots.load_arm_model(path, tuple(arm_joints), mount_frame, with_visuals=False)
        arm = cls(loaded.model, base, ee_frame, name=kwargs.pop("name", str(path)), **kwargs)
        arm._urdf = (str(path), tuple(arm_joints), mount_frame)
        return arm

    def visual_model(self) -> pin.GeometryModel:
        """Visual geometry of the arm (meshes resolved), loaded once on first use."""
        if self._visual_model is None:
            if self._robot is not None:
                loaded = robots.load_robot(self._robot, with_visuals=True)
            else:
                loaded = robots.load_arm_model(*self._urdf, with_visuals=True)
            self._visual_model = loaded.visual_model
        return self._visual_model

    # ------------------------------------------------------------------ attributes
    @property
    def nq(self) -> int:
        return self.model.nq

    @property
    def nv(self) -> int:
        return self.model.nv

    @property
    def lower(self) -> np.ndarray:
        """Lower joint position limits, shape (nq,), rad."""
        return self.model.lowerPositionLimit

    @property
    def upper(self) -> np.ndarray:
        """Upper joint position limits, shape (nq,), rad."""
        return self.model.upperPositionLimit

    @property
    def velocity_limit(self) -> np.ndarray:
        """Joint velocity limits, shape (nv,), rad/s."""
        return self.model.velocityLimit

    @property
    def effort_limit(self) -> np.ndarray:
        """Joint torque limits, shape (nv,), N m."""
        return self.model.effortLimit

    def __repr__(self) -> str:
        return f"Arm({self.name!r}, nv={self.nv}, ee_frame={self.ee_frame!r})"

    # ------------------------------------------------------------------ kinematics
    def ee_pose(self, q) -> pin.SE3:
        """End-effector placement in the world, ``wMee`` (2.1)."""
        pin.forwardKinematics(self.model, self.data, self._q(q))
        return self.base * pin.updateFramePlacement(self.model, self.data, self.ee_id)

    def jacobian(self, q) -> np.ndarray:
        """Geometric Jacobian (2.3), shape (6, nv): ``[v; w]`` of the EE origin in world axes."""
        J = pin.computeFrameJacobian(self.model, self.data, self._q(q), self.ee_id, LWA)
        return self._R6 @ J

    def bias_acceleration(self, q, v) -> np.ndarray:
        """``Jdot(q, v) v``, shape (6,): classical EE acceleration at ``ddq = 0``, world axes."""
        pin.forwardKinematics(self.model, self.data, self._q(q), self._v(v), np.zeros(self.nv))
        a = pin.getFrameClassicalAcceleration(self.model, self.data, self.ee_id, LWA)
        return self._R6 @ a.vector

    # ------------------------------------------------------------------ dynamics
    def joint_inertia(self, q) -> np.ndarray:
        """Joint-space inertia Lambda(q) of (2.4), shape (nv, nv), symmetric."""
        M = pin.crba(self.model, self.data, self._q(q))
        return np.triu(M) + np.triu(M, 1).T

    def nonlinear_effects(self, q, v) -> np.ndarray:
        """Gamma(q, v) of (2.4), shape (nv,): Coriolis, centrifugal and gravity torques, N m."""
        return pin.nonLinearEffects(self.model, self.data, self._q(q), self._v(v)).copy()

    def terms(self, q, v) -> ArmTerms:
        """J, Jdot v, Lambda and Gamma at ``(q, v)`` from one pass of Pinocchio algorithms."""
        q, v = self._q(q), self._v(v)
        model, data = self.model, self.data
        pin.computeAllTerms(model, data, q, v)
        pin.updateFramePlacement(model, data, self.ee_id)
        J = self._R6 @ pin.getFrameJacobian(model, data, self.ee_id, LWA)
        pin.forwardKinematics(model, data, q, v, np.zeros(self.nv))
        bias = self._R6 @ pin.getFrameClassicalAcceleration(model, data, self.ee_id, LWA).vector
        M = data.M
        return ArmTerms(J, bias, np.triu(M) + np.triu(M, 1).T, data.nle.copy())

    def task_inertia(self, q, damping: float | None = None) -> np.ndarray:
        """Operational-space inertia M^Lambda = (J Lambda^-1 J^T)^-1 of (2.10), shape (6, 6).

        Parameters
        ----------
        damping : float, optional
            If given, return ``(J Lambda^-1 J^T + damping^2 I)^-1`` and skip the singularity
            check. Without it a pose with sigma_min(J) < singular_tol raises
            :class:`SingularPoseError`.
        """
        J = self.jacobian(q)
        Minv = J @ np.linalg.solve(self.joint_inertia(q), J.T)
        if damping is None:
            self.check_regular(J)
            return _sym_inverse(Minv)
        return _sym_inverse(Minv + damping**2 * np.eye(6))

    def dynamically_consistent_inverse(self, q) -> np.ndarray:
        """J_bar = Lambda^-1 J^T M^Lambda of (3.82), shape (nv, 6); ``J @ J_bar == I``."""
        J = self.jacobian(q)
        self.check_regular(J)
        LinvJT = np.linalg.solve(self.joint_inertia(q), J.T)
        return LinvJT @ _sym_inverse(J @ LinvJT)

    def nullspace_projector(self, q) -> np.ndarray:
        """Dynamically consistent null-space projector N = I - J_bar J, shape (nv, nv).

        N maps joint velocities/accelerations into the null space of J (``J N = 0``); its
        transpose ``N.T`` projects torques so that they produce no EE acceleration
        (``J Lambda^-1 N.T = 0``).
        """
        return np.eye(self.nv) - self.dynamically_consistent_inverse(q) @ self.jacobian(q)

    def sigma_min(self, q) -> float:
        """Smallest singular value of the world-axes Jacobian at ``q``."""
        return float(np.linalg.svd(self.jacobian(q), compute_uv=False)[-1])

    def check_regular(self, J: np.ndarray) -> None:
        """Raise :class:`SingularPoseError` when sigma_min(J) < singular_tol."""
        smin = float(np.linalg.svd(J, compute_uv=False)[-1])
        if smin < self.singular_tol:
            raise SingularPoseError(self.name, smin, self.singular_tol)

    # ------------------------------------------------------------------ inverse kinematics
    def inverse_kinematics(self, target, q0=None, tol=1e-12, max_iter=200, restarts=8, seed=0) -> IKResult:
        """Joint configuration putting the EE at ``target`` (world ``pin.SE3``), within limits.

        Levenberg-Marquardt on ``log6(target^-1 wMee)`` with the exact Jacobian of the log
        (``Jlog6``), clamped to joint limits, restarted from seeded random configurations
        when a run stalls. Success means residual <= ``tol``.
        """
        target = self.base.inverse() * pin.SE3(target)  # target in the base frame
        rng = np.random.default_rng(seed)
        q = np.clip(pin.neutral(self.model) if q0 is None else self._q(q0), self.lower, self.upper)
        best = None
        for _ in range(restarts + 1):
            res = self._ik_run(target, q, tol, max_iter)
            if best is None or res.residual < best.residual:
                best = res
            if res.success:
                break
            q = rng.uniform(self.lower, self.upper)
        return best

    def _ik_run(self, bMdes, q, tol, max_iter) -> IKResult:
        model, data = self.model, self.data
        err_norm = np.inf
        for it in range(max_iter):
            pin.forwardKinematics(model, data, q)
            bMee = pin.updateFramePlacement(model, data, self.ee_id)
            err = pin.log6(bMdes.actInv(bMee)).vector
            err_norm = float(np.linalg.norm(err))
            if err_norm <= tol:
                return IKResult(q, err_norm, it, True)
            J = pin.Jlog6(bMdes.actInv(bMee)) @ pin.computeFrameJacobian(model, data, q, self.ee_id, pin.LOCAL)
            mu = 1e-10 + 1e-3 * err_norm**2
            dq = -J.T @ np.linalg.solve(J @ J.T + mu * np.eye(6), err)
            q = np.clip(pin.integrate(model, q, dq), self.lower, self.upper)
        return IKResult(q, err_norm, max_iter, err_norm <= tol)

    # ------------------------------------------------------------------ input checks
    def _q(self, q) -> np.ndarray:
        q = np.asarray(q, dtype=float)
        if q.shape != (self.nq,):
            raise ValueError(f"q for arm {self.name!r} has shape {q.shape}; expected ({self.nq},)")
        return q

    def _v(self, v) -> np.ndarray:
        v = np.asarray(v, dtype=float)
        if v.shape != (self.nv,):
            raise ValueError(f"v for arm {self.name!r} has shape {v.shape}; expected ({self.nv},)")
        return v


def _sym_inverse(A: np.ndarray) -> np.ndarray:
    """Inverse of a symmetric positive-definite matrix, symmetrized."""
    Ainv = np.linalg.inv(A)
    return 0.5 * (Ainv + Ainv.T)
