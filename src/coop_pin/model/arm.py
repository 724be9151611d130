"""One robot arm: a Pinocchio model rooted in the world at the arm's base, and its end-effector frame.

The arm's model is a **world-rooted copy** of the model it is built from
(:func:`coop_pin.model.rooting.rerooted_model`):
the base placement ``wMb`` is folded into the joints and frames attached to the universe and
``model.gravity`` is the world gravity, so Pinocchio's world frame is this project's world frame.
Every task-space quantity of thesis section 2.1 therefore comes straight out of Pinocchio in
**world axes at the end-effector frame origin** (LOCAL_WORLD_ALIGNED), twists ``[v; w]``,
wrenches ``[f; t]``, classical accelerations (2.32); a tilted or upside-down base needs no
rotation afterwards. Joint-space quantities (2.4) do not depend on the rooting.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from functools import partial
from typing import NamedTuple

import numpy as np
import pinocchio as pin

from coop_pin.model import robots
from coop_pin.model.errors import InputError, SingularPoseError
from coop_pin.model.ik import IKResult, solve_ik
from coop_pin.model.rooting import rerooted_geometry, rerooted_model

GRAVITY = np.array([0.0, 0.0, -9.81])
LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED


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


class EEState(NamedTuple):
    """End-effector state from one forward-kinematics pass, world axes at the EE origin.

    Attributes
    ----------
    pose : pinocchio.SE3            ``wMee`` (2.1)
    J : ndarray, shape (6, n)       geometric Jacobian (2.3), ``[v; w]``
    acceleration : ndarray, shape (6,)
        Classical EE acceleration ``J a + Jdot v`` at joint acceleration ``a`` (2.32); with
        ``a = 0`` the bias ``Jdot v``.
    """

    pose: pin.SE3
    J: np.ndarray
    acceleration: np.ndarray


def check_regular_jacobians(J, singular_tol: Sequence[float], names: Sequence[str], shift=None) -> None:
    """Raise :class:`SingularPoseError` for the first arm i with ``sigma_min(J_i) < singular_tol_i``.

    The exact test of regularity, i.e. of the existence of M^Lambda (2.10):
    ``J_i J_i^T - tol_i^2 I`` has a Cholesky factor iff ``sigma_min(J_i) > tol_i``, so one
    batched factorization decides for every arm. Only when it fails are singular values
    computed (by SVD of ``J_i``, accurate near rank loss, unlike the eigenvalues of
    ``J_i J_i^T``) to name the arm and its sigma_min.

    Parameters
    ----------
    J : ndarray, shape (N, 6, n)
        Jacobians (2.3), world axes; zero padding columns do not change the singular values.
    singular_tol : sequence of float, length N
        Smallest admissible sigma_min per arm.
    names : iterable of str, length N
        Arm names for the error; only read when an arm is singular.
    shift : ndarray, shape (N, 6, 6), optional
        ``tol_i^2 I``, precomputed by callers in a hot loop.
    """
    if shift is None:
        shift = np.asarray(singular_tol, dtype=float)[:, None, None] ** 2 * np.eye(6)
    try:
        np.linalg.cholesky(J @ J.transpose(0, 2, 1) - shift)
        return
    except np.linalg.LinAlgError:
        pass
    sigma_min = np.linalg.svd(J, compute_uv=False)[:, -1] if J.shape[2] >= 6 else np.zeros(len(J))
    for name, s, t in zip(names, sigma_min, singular_tol):
        if s < t:
            raise SingularPoseError(name, s, t)


class Arm:
    """A fixed-base arm rooted in the world at its base placement, with an end-effector frame.

    Parameters
    ----------
    model : pinocchio.Model
        The arm in its own base frame. It is copied and never modified: :attr:`model` is the
        world-rooted copy (:func:`coop_pin.model.rooting.rerooted_model`).
    base : pinocchio.SE3, optional
        Placement of the base in the world, ``wMb``; identity by default.
    ee_frame : str
        Name of the end-effector frame in ``model``.
    gravity : array_like, shape (3,)
        Gravity in world axes, m/s^2.
    name : str
        Label used in messages.
    singular_tol : float
        Smallest admissible sigma_min(J) for undamped task-space inverses.
    visual_model : pinocchio.GeometryModel, optional
        Visual geometry of ``model`` (base frame), for display; registry and URDF arms load
        theirs on demand.

    Attributes
    ----------
    model, data : pinocchio.Model, pinocchio.Data
        World-rooted model and its own data.
    ee_id : int
        Frame id of ``ee_frame`` (the same in ``model`` and in the model given).
    """

    def __init__(self, model, base=None, ee_frame=None, gravity=GRAVITY, name="arm", singular_tol=1e-3,
                 visual_model=None):
        if ee_frame is None or not model.existFrame(ee_frame):
            raise InputError("ee_frame", ee_frame, f"a frame of model {name!r}: {[f.name for f in model.frames]}")
        base = pin.SE3.Identity() if base is None else pin.SE3(base)
        self._adopt(rerooted_model(model, base, gravity), base, ee_frame, name, singular_tol)
        self._visual = None if visual_model is None else rerooted_geometry(visual_model, base)
        self._load_visual: Callable[[], pin.GeometryModel] | None = None

    def _adopt(self, world_model: pin.Model, base: pin.SE3, ee_frame: str, name: str, singular_tol: float) -> None:
        """Take ``world_model`` (already rooted at ``base``) as this arm's model."""
        self.model, self._base, self.ee_frame = world_model, base, ee_frame
        self.ee_id = world_model.getFrameId(ee_frame)
        self.name, self.singular_tol = name, float(singular_tol)
        self.data = world_model.createData()
        self._upper = np.triu(np.ones((world_model.nv, world_model.nv), dtype=bool))
        self._zero = np.zeros(world_model.nv)

    # ------------------------------------------------------------------ construction
    @classmethod
    def from_robot(cls, name: str, base=None, ee_frame: str | None = None, **kwargs) -> Arm:
        """Arm ``name`` of the registry (:data:`coop_pin.model.robots.ROBOTS`) at placement ``base``.

        For Baxter arms ``base`` places the arm's mount (``*_arm_mount``), not Baxter's pelvis.
        """
        spec = robots.spec(name)
        arm = cls(robots.load_robot(name).model, base, ee_frame or spec.ee_frame, name=name, **kwargs)
        arm._load_visual = partial(_rooted_visual, partial(robots.load_robot, name, with_visuals=True), arm._base)
        return arm

    @classmethod
    def from_urdf(cls, path, arm_joints, ee_frame: str, base=None, mount_frame=None, package_dirs=(), locked=None,
                  urdf_base=None, **kwargs) -> Arm:
        """Arm from any URDF (:func:`coop_pin.model.robots.load_arm_model`): joints not in
        ``arm_joints`` are locked at their ``locked`` value (rad or m) or at neutral.

        ``base`` places the mount (``mount_frame``, default the URDF root) in the world;
        ``urdf_base`` places the URDF root instead (give at most one). ``package_dirs`` are
        searched for ``package://`` meshes. Scenario files and ``coop-pin check-arm`` also
        require ``ee_frame`` downstream of the last arm joint
        (:func:`~coop_pin.model.robots.check_ee_downstream`).
        """
        joints, locked = tuple(arm_joints), dict(locked or {})
        load = partial(robots.load_arm_model, path, joints, mount_frame, package_dirs=tuple(package_dirs),
                       locked=locked)
        loaded = load(with_visuals=False)
        if urdf_base is not None:
            base = pin.SE3(urdf_base) * loaded.urdf_M_base
        arm = cls(loaded.model, base, ee_frame, name=kwargs.pop("name", str(path)), **kwargs)
        arm._load_visual = partial(_rooted_visual, partial(load, with_visuals=True), arm._base)
        return arm

    def derived(self, edit: Callable[[pin.Model], None] | None = None, name: str | None = None) -> Arm:
        """A copy of this arm with its own Pinocchio model and data, the model optionally edited.

        Controllers own such copies (their Pinocchio data must not be shared), and estimated
        or "true" models (:func:`coop_pin.model.perturbation.perturbed_arm`) are copies with
        edited inertias.

        Parameters
        ----------
        edit : callable, optional
            ``edit(model)`` changes, in place, a copy of this arm's world-rooted :attr:`model`.
            Body inertias ``model.inertias[j]`` (j >= 1) sit in their joint frames, so they
            read the same as in the base-frame model.
        name : str, optional
            Defaults to this arm's name.

        Returns
        -------
        Arm
            Same base, EE frame, singular_tol and visual geometry (shared with this arm).
        """
        model = pin.Model(self.model)
        if edit is not None:
            edit(model)
        arm = object.__new__(type(self))
        arm._adopt(model, self._base, self.ee_frame, self.name if name is None else name, self.singular_tol)
        arm._visual, arm._load_visual = None, self.visual_model
        return arm

    def visual_model(self) -> pin.GeometryModel:
        """Visual geometry (meshes resolved) of :attr:`model`: placements in the parent joints'
        frames, those fixed to the universe in the world. Loaded once on first use; derived arms
        share their source's; an arm built from a bare model without ``visual_model`` has none
        (an empty GeometryModel)."""
        if self._visual is None:
            self._visual = pin.GeometryModel() if self._load_visual is None else self._load_visual()
        return self._visual

    # ------------------------------------------------------------------ attributes
    @property
    def base(self) -> pin.SE3:
        """Placement of the base in the world, ``wMb`` (a copy: it is folded into :attr:`model`)."""
        return pin.SE3(self._base)

    @property
    def gravity(self) -> np.ndarray:
        """Gravity of :attr:`model`, world axes, shape (3,), m/s^2."""
        return self.model.gravity.linear.copy()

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
        return pin.updateFramePlacement(self.model, self.data, self.ee_id)

    def jacobian(self, q) -> np.ndarray:
        """Geometric Jacobian (2.3), shape (6, nv): ``[v; w]`` of the EE origin in world axes."""
        return pin.computeFrameJacobian(self.model, self.data, self._q(q), self.ee_id, LWA)

    def bias_acceleration(self, q, v) -> np.ndarray:
        """``Jdot(q, v) v``, shape (6,): classical EE acceleration at ``ddq = 0``, world axes."""
        pin.forwardKinematics(self.model, self.data, self._q(q), self._v(v), self._zero)
        return pin.getFrameClassicalAcceleration(self.model, self.data, self.ee_id, LWA).vector

    def ee_state(self, q, v, a) -> EEState:
        """EE placement, Jacobian and ``J a + Jdot v`` at ``(q, v, a)`` from one forward-kinematics
        pass: what a controller needs per period (see :class:`EEState`).

        For the 1 kHz control path ``q, v, a`` (float arrays of shape (nv,)) are not checked
        here; Pinocchio rejects wrong sizes."""
        model, data, ee = self.model, self.data, self.ee_id
        pin.forwardKinematics(model, data, q, v, a)
        wMee = pin.updateFramePlacement(model, data, ee)                      # returned by value
        pin.computeJointJacobians(model, data)
        J = pin.getFrameJacobian(model, data, ee, LWA)
        return EEState(wMee, J, pin.getFrameClassicalAcceleration(model, data, ee, LWA).vector)

    # ------------------------------------------------------------------ dynamics
    def joint_inertia(self, q) -> np.ndarray:
        """Joint-space inertia Lambda(q) of (2.4), shape (nv, nv), symmetric."""
        M = pin.crba(self.model, self.data, self._q(q))
        return np.where(self._upper, M, M.T)                        # crba fills the upper triangle only

    def nonlinear_effects(self, q, v) -> np.ndarray:
        """Gamma(q, v) of (2.4), shape (nv,): Coriolis, centrifugal and gravity torques, N m."""
        return pin.nonLinearEffects(self.model, self.data, self._q(q), self._v(v)).copy()

    def terms(self, q, v) -> ArmTerms:
        """J, Jdot v, Lambda and Gamma at ``(q, v)`` from one pass of Pinocchio algorithms."""
        q, v = self._q(q), self._v(v)
        model, data = self.model, self.data
        pin.computeAllTerms(model, data, q, v)
        pin.updateFramePlacement(model, data, self.ee_id)
        J = pin.getFrameJacobian(model, data, self.ee_id, LWA)
        Lambda, Gamma = np.where(self._upper, data.M, data.M.T), data.nle.copy()
        pin.forwardKinematics(model, data, q, v, self._zero)
        bias = pin.getFrameClassicalAcceleration(model, data, self.ee_id, LWA).vector
        return ArmTerms(J, bias, Lambda, Gamma)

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
        """Raise :class:`SingularPoseError` when sigma_min(J) < singular_tol; ``J``: shape (6, nv),
        world axes (the exact test :func:`check_regular_jacobians`)."""
        check_regular_jacobians(np.asarray(J, dtype=float)[None], (self.singular_tol,), (self.name,))

    # ------------------------------------------------------------------ inverse kinematics
    def inverse_kinematics(self, target, q0=None, tol=1e-12, max_iter=200, restarts=8, seed=0,
                           within_limits=True) -> IKResult:
        """Joint configuration putting the EE at ``target`` (world ``pin.SE3``): :func:`~coop_pin.model.ik.solve_ik`.

        Damped least squares (Levenberg-Marquardt) on the closure error from ``q0`` (default:
        neutral), clipped to the joint limits unless ``within_limits=False``, with ``restarts``
        seeded random restarts while a run stalls. Success means residual <= ``tol``.
        """
        q0 = pin.neutral(self.model) if q0 is None else self._q(q0)
        return solve_ik(self, pin.SE3(target), q0, tol, max_iter, restarts, seed, within_limits)

    # ------------------------------------------------------------------ input checks
    def _q(self, q) -> np.ndarray:
        return self._vector(q, "q", self.nq)

    def _v(self, v) -> np.ndarray:
        return self._vector(v, "v", self.nv)

    def _vector(self, x, name: str, n: int) -> np.ndarray:
        x = np.asarray(x, dtype=float)
        if x.shape != (n,):
            raise InputError(name, x.shape, f"shape ({n},) for arm {self.name!r}")
        return x


def _rooted_visual(load: Callable[[], robots.ArmModel], wMb: pin.SE3) -> pin.GeometryModel:
    """The visual geometry ``load()`` returns (base frame), rooted in the world at ``wMb``."""
    return rerooted_geometry(load().visual_model, wMb)


def _sym_inverse(A: np.ndarray) -> np.ndarray:
    """Inverse of a symmetric positive-definite matrix, symmetrized."""
    Ainv = np.linalg.inv(A)
    return 0.5 * (Ainv + Ainv.T)
