"""Object-level coordination (thesis Fig. 3.5): from a desired object trajectory to one
setpoint per arm.

- desired object wrench by inverse object dynamics (2.25) with gravity compensation:
  ``h_o^d = M_o xdd_o^d + C_o xd_o^d + h_g``, ``h_g = [-m_o g; 0]`` (2.26);
- load distribution (3.16) ``h_bar^d = G^+ h_o^d`` with any generalized inverse (Moore-Penrose
  (3.25) by default) and ``h_i^d = -h_bar_i^d`` on the end effectors (2.42);
- kinematic coordination (3.32) ``xd^d = G^T xd_o^d``, integrated from each arm's own initial
  pose (Remark "Motion setpoint computation"), with the matching accelerations (2.32), (2.36);
- internal wrench command ``h^{int,d} = A^T z`` (3.84), added to the desired EE wrenches as
  the feed-forward of (3.87).

Everything uses the coordinator's *estimates* of the object inertia and of the grasps
``oMee_i``; with biased grasps (Example 8) the setpoints are those the arms would really get.
Two ways to place the setpoints:

- ``anchor=True`` (default): integrated from each arm's measured initial pose, so only the grasp
  *positions* enter (through the motion and the load distribution), never the orientations;
- ``anchor=False``: built from the estimates themselves, ``wMee_i^d = wMo^d oMee_i_hat`` (the
  self-tuning scheme of Fig. 4.4), and :meth:`ObjectCoordinator.set_grasps` replaces the
  estimates while the loop runs: the grasp matrix, the load distribution (4.13) and the desired
  EE poses are rebuilt from them, so a biased estimate's internal wrench falls as it converges.
  With ``blend = T > 0`` the setpoints start at the arms' measured poses and reach the
  estimate-based ones at ``t = T`` along a quintic ramp (no step into biased setpoints at t = 0).

World axes throughout; wrenches on the end effectors.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import pinocchio as pin

from coop_pin.control.signals import ArmSetpoint
from coop_pin.control.tasks import ObjectSetpoint, QuinticLaw
from coop_pin.dynamics.compiled import coordinator_kernel
from coop_pin.kernels import compiled
from coop_pin.model import checks as check
from coop_pin.model.errors import InputError
from coop_pin.model.grasp import grasp_blocks_and_bias, grasp_matrix, grasp_pinv, relative_constraint_matrix
from coop_pin.model.system import RigidObject


def desired_object_wrench(obj: RigidObject, sp: ObjectSetpoint, gravity) -> np.ndarray:
    """Inverse object dynamics (2.25) without disturbance, shape (6,), N and N m at the COM.

    ``h_o^d = M_o xdd_o^d + C_o xd_o^d + h_g`` with ``C_o xd_o = [0; w x (I_o w)]`` and
    ``h_g = [-m_o g; 0]`` (2.26); ``I_o`` in world axes at the desired orientation.
    """
    R = sp.pose.rotation
    I_w = R.dot(obj.inertia).dot(R.T)
    w = sp.twist[3:]
    out = np.empty(6)
    out[:3] = obj.mass * (sp.acceleration[:3] - np.asarray(gravity, dtype=float))
    out[3:] = I_w.dot(sp.acceleration[3:]) + pin.skew(w).dot(I_w.dot(w))          # w x (I_w w)
    return out


def distribute_object_wrench(G: np.ndarray, h_o_d: np.ndarray, inverse: Callable | None = None) -> np.ndarray:
    """Object-side EE wrenches ``h_bar^d = G^+ h_o^d`` (3.16), shape (N, 6).

    Parameters
    ----------
    G : ndarray, shape (6, 6N)
        Grasp matrix (2.45).
    inverse : callable ``G -> G^+``, optional
        Any generalized (right) inverse; defaults to Moore-Penrose ``G^T (G G^T)^-1``
        (3.28)-(3.29), which (3.25) writes out for grasps with ``sum_i r_i = 0``.
    """
    return ((grasp_pinv if inverse is None else inverse)(G) @ h_o_d).reshape(-1, 6)


def internal_wrench_command(r: np.ndarray, z: np.ndarray) -> np.ndarray:
    """``h^{int,d} = A^T z`` (3.84), shape (N, 6), wrenches on the end effectors.

    A is the relative-kinematics constraint with reference end effector 1 (grasp.py); row
    block i of z is a wrench on EE i+1 at its origin, so ``z = [f e; 0]`` with e the unit
    vector from EE 1 to EE 2 squeezes the object with ``f`` N for f > 0 (the object pushes the
    end effectors apart) and pulls it apart for f < 0.
    """
    A = relative_constraint_matrix(r)
    return (A.T @ check.array("z", z, (A.shape[0],))).reshape(-1, 6)


def squeeze_command(grasps, force: float) -> np.ndarray | None:
    """z of (3.84) in object axes: ``force`` (N) along the unit vector from grasp 1 to grasp 2
    (> 0 squeezes, Theorem 8), shape (6(N-1),); None for zero force.

    Parameters
    ----------
    grasps : list of pinocchio.SE3
        ``oMee_i``; at least two.
    """
    if force == 0.0:
        return None
    e = grasps[1].translation - grasps[0].translation
    z = np.zeros(6 * (len(grasps) - 1))
    z[:3] = force * e / np.linalg.norm(e)
    return z


class ObjectCoordinator:
    """Desired object trajectory -> per-arm setpoints x_i^d and wrenches h_i^d (Fig. 3.5).

    With the Moore-Penrose load distribution (``inverse=None``) and outside a start blend, the
    setpoints come from one call of the compiled kernel ``"coordinator"``
    (:func:`coop_pin.dynamics.compiled.coordinator_kernel`, made at :meth:`start` and
    :meth:`set_grasps`) at the instants where :func:`coop_pin.kernels.compiled` allows it both when
    the kernel was made and then; else from the Python code of this class, the reference
    (:func:`coop_pin.reference`). The two agree to round-off.

    Parameters
    ----------
    task : callable ``t -> ObjectSetpoint``
        Desired object trajectory, e.g. :class:`coop_pin.control.tasks.ObjectTask`.
    obj : RigidObject
        The coordinator's model of the object (mass, inertia).
    grasps : list of pinocchio.SE3
        The coordinator's estimates of ``oMee_i``; their translations give ``^o r_i``.
    gravity : array_like, shape (3,)
        World gravity, m/s^2.
    inverse : callable ``G -> G^+``, optional
        Load distribution (3.16); Moore-Penrose (3.25) by default.
    z : array_like, shape (6(N-1),), optional
        Internal wrench command in *object* axes (each 6-block rotated by wMo^d(t)); zero if None.
    anchor : bool
        Integrate the setpoints from the measured initial EE poses (True) or build them from the
        grasp estimates (False; required by :meth:`set_grasps`).
    blend : float
        Only with ``anchor=False``: seconds over which the setpoint poses go from the measured
        initial EE poses to ``wMo^d oMee_i_hat`` (see :meth:`start`); 0 (default) steps at t = 0.
    """

    def __init__(self, task, obj: RigidObject, grasps, gravity, inverse: Callable | None = None, z=None,
                 anchor: bool = True, blend: float = 0.0):
        self.task, self.object, self.gravity, self.inverse = task, obj, np.asarray(gravity, float), inverse
        self.N, self.anchor = len(grasps), bool(anchor)
        zero = isinstance(blend, (int, float)) and blend == 0
        self.blend = 0.0 if zero else check.positive_number("blend", blend, "s")
        self._ramp = QuinticLaw(self.blend) if self.blend > 0.0 else None
        if self.blend > 0.0 and self.anchor:
            raise InputError("blend", blend, "0 with anchor=True (its setpoints start at the measured poses)")
        self.z = None if z is None else check.array("z", z, (6 * (self.N - 1),))
        self.offsets, self._gap, self._kernel = None, None, None
        self._use(grasps)

    def _use(self, grasps) -> None:
        """Grasp estimates ``oMee_i`` -> ``^o r_i`` (N, 3), ``oR_i`` (N, 3, 3), ``G_o^+`` and ``A^T z``."""
        self.o_r = check.array("grasps", [g.translation for g in grasps], (self.N, 3))
        self.o_R = None if self.anchor else np.array([g.rotation for g in grasps])
        self._pinv_o = grasp_pinv(grasp_matrix(self.o_r)) if self.inverse is None else None
        self._h_int_o = None if self.z is None else internal_wrench_command(self.o_r, self.z)
        self._make_kernel()

    def _make_kernel(self) -> None:
        """The compiled setpoints for the current constants, once :meth:`start` has fixed them."""
        use = compiled("coordinator") and self._pinv_o is not None and self.offsets is not None
        self._kernel = coordinator_kernel(self.object, self.gravity, self.o_r, self.o_R, self.offsets, self._pinv_o,
                                          self._h_int_o) if use else None

    def set_grasps(self, grasps) -> None:
        """Use new grasp estimates ``oMee_i`` (list of N pinocchio.SE3) from the next call on.

        Rebuilds ``G(^o r_hat)``, its Moore-Penrose inverse (3.28) for the load distribution
        (4.13), the internal wrench command (3.84) and the setpoint poses ``wMo^d oMee_i_hat``.

        Raises
        ------
        InputError
            ``name="anchor"`` for an anchored coordinator (its setpoints come from the measured
            initial poses, not from the estimates); ``name="grasps"`` for a wrong count.
        """
        if self.anchor:
            raise InputError("anchor", True, "a coordinator made with anchor=False (setpoints from the estimates)")
        self._use(grasps)

    @classmethod
    def from_system(cls, system, task, grasps=None, obj=None, **kwargs) -> ObjectCoordinator:
        """Coordinator with ``system``'s object and grasps unless estimates are given."""
        return cls(task, system.object if obj is None else obj, system.grasps if grasps is None else grasps,
                   system.gravity, **kwargs)

    def start(self, ee_poses0) -> None:
        """Anchor the integrated setpoints (3.32) at the arms' measured initial EE poses.

        Integrating ``xd_i^d = G_i^T xd_o^d`` from ``x_i(0)`` gives
        ``p_i^d(t) = p_o^d(t) + R_o^d(t) ^o r_i + c_i`` with the constant ``c_i`` fixed at t = 0
        and ``R_i^d(t) = R_o^d(t) R_o^d(0)^T R_i(0)``.
        Without ``anchor``: ``c_i = 0`` and ``oR_i`` stays the estimate; with ``blend = T > 0`` the
        gap from the estimate-based to the measured initial pose, in object axes at the desired
        initial object pose, ``d_i = R_o^d(0)^T (p_i(0) - p_o^d(0)) - ^o r_i_hat`` and
        ``phi_i = log(R_o^d(0)^T R_i(0) oR_i_hat^T)``, is kept and closed by the ramp of
        :meth:`__call__` (fixed here: estimates set during the blend do not move its start).
        """
        if len(ee_poses0) != self.N:
            raise InputError("ee_poses0", len(ee_poses0), f"one initial EE pose per arm, N = {self.N}")
        wMo0 = self.task(0.0).pose
        if not self.anchor:
            self.offsets = np.zeros((self.N, 3))
            oMee0 = [wMo0.inverse() * M for M in ee_poses0]
            self._gap = (np.array([M.translation for M in oMee0]) - self.o_r,
                         np.array([pin.log3(M.rotation @ R.T) for M, R in zip(oMee0, self.o_R)]))
            self._make_kernel()
            return
        self.o_R = np.array([wMo0.rotation.T @ M.rotation for M in ee_poses0])       # (N, 3, 3)
        self.offsets = np.array([M.translation - wMo0.translation - wMo0.rotation @ r
                                 for M, r in zip(ee_poses0, self.o_r)])
        self._make_kernel()

    def __call__(self, t: float) -> list[ArmSetpoint]:
        """Setpoints of every arm at time ``t`` (s).

        The wrench ``h_i^d`` is in world axes: with ``anchor=False`` it is the EE-frame command
        ``-calG^+(r_hat, dq_hat) h_o^d`` of (4.13) (block i: ``-oR_i_hat^T h_bar_i``) expressed
        through the desired EE orientation ``R_i^d = R_o^d oR_i_hat``, i.e. ``-R_o^d h_bar_i``.
        """
        if self.offsets is None:
            raise RuntimeError("call ObjectCoordinator.start(ee_poses0) with the arms' initial EE poses first")
        sp = self.task(t)
        if self._kernel is not None and compiled("coordinator") and not (self.blend > 0.0 and t < self.blend):
            out = self._kernel.setpoints(sp.pose, sp.twist, sp.acceleration)
            return [ArmSetpoint(M, out.twists[i], out.accelerations[i], out.wrenches[i])
                    for i, M in enumerate(out.poses)]
        R = sp.pose.rotation
        r = self.o_r.dot(R.T)                                                 # world-axes ^o r_i
        h = -self._object_side_wrenches(R, r, desired_object_wrench(self.object, sp, self.gravity))
        if self._h_int_o is not None:
            h = h + _rotate_blocks(self._h_int_o, R)                          # A^T z (3.84), world
        if self.blend > 0.0 and t < self.blend:
            return self._blended(t, sp, h)
        Gb, b = grasp_blocks_and_bias(r, pin.skew(sp.twist[3:]))             # G_i (2.45), b_i (2.41)
        twist = sp.twist.dot(Gb)                                              # G_i^T xd_o (2.31), (N, 6)
        acc = sp.acceleration.dot(Gb) + b                                     # G_i^T xdd_o + b_i (2.32)
        R_i, p_i = R.dot(self.o_R), sp.pose.translation + r + self.offsets  # R_i: (3, N, 3)
        return [ArmSetpoint(pin.SE3(R_i[:, i], p_i[i]), twist[i], acc[i], h[i]) for i in range(self.N)]

    def _blended(self, t: float, sp: ObjectSetpoint, h: np.ndarray) -> list[ArmSetpoint]:
        """Setpoints during the start blend, ``c = 1 - s(t / T)`` with the quintic ramp s:
        ``wMee_i^d = wMo^d [exp(c S(phi_i)) oR_i_hat, ^o r_i_hat + c d_i]``, and their exact
        twists and classical accelerations (2.31)-(2.32) with the ramp's rate ``c' d_i``, ``c' phi_i``
        (object axes), so that at t = 0 the setpoints are the measured poses at rest."""
        c, dc, ddc = (-x for x in self._ramp(t))
        c += 1.0
        d, phi = self._gap
        R, w, dw = sp.pose.rotation, sp.twist[3:], sp.acceleration[3:]
        u, du, ddu = (R @ x for x in ((self.o_r + c * d).T, dc * d.T, ddc * d.T))        # world, (3, N)
        nu, dnu = R @ (dc * phi.T), R @ (ddc * phi.T)
        out = []
        for i in range(self.N):
            wu, w_du = np.cross(w, u[:, i]), np.cross(w, du[:, i])
            twist = np.concatenate([sp.twist[:3] + wu + du[:, i], w + nu[:, i]])
            a_lin = sp.acceleration[:3] + np.cross(dw, u[:, i]) + np.cross(w, wu) + 2.0 * w_du + ddu[:, i]
            acc = np.concatenate([a_lin, dw + np.cross(w, nu[:, i]) + dnu[:, i]])
            pose = pin.SE3(R @ pin.exp3(c * phi[i]) @ self.o_R[i], sp.pose.translation + u[:, i])
            out.append(ArmSetpoint(pose, twist, acc, h[i]))
        return out

    def _object_side_wrenches(self, R, r, h_o_d) -> np.ndarray:
        """``h_bar^d = G^+ h_o^d`` (3.16), shape (N, 6). Moore-Penrose as
        ``blkdiag(R, ..., R) G_o^+ blkdiag(R, R)^T h_o^d`` with G_o^+ of the object-axes grasps
        (fixed, computed once), which equals ``G^T (G G^T)^-1 h_o^d`` for ``G = G(R ^o r)``."""
        if self._pinv_o is None:
            return distribute_object_wrench(grasp_matrix(r), h_o_d, self.inverse)
        return _rotate_blocks(self._pinv_o.dot(_rotate_blocks(h_o_d, R.T)).reshape(-1, 6), R)


def _rotate_blocks(x: np.ndarray, R: np.ndarray) -> np.ndarray:
    """Every 3-block of ``x`` (shape (..., 6)) rotated by R: ``[R f; R t]``, same shape."""
    return x.reshape(-1, 3).dot(R.T).reshape(x.shape)
