"""The closure error of a grasp and the one inverse-kinematics solver that drives it to zero.

**Closure error.** For an end effector at ``oMee = (R, p)`` and its desired placement
``oMdes = (R_des, p_des)``, both in one frame o (the world; for grasp i of a closed chain
``wMdes = wMo oMee_i``), the closure error is the twist that carries the desired frame onto
the EE frame in unit time, in o's axes:

    e = blockdiag(R_des, R_des) log6(oMdes^-1 oMee) = [V(phi)^-1 (p - p_des); phi],

    phi = log3(R R_des^T),                       shape (6,), [m; rad],

with V the left Jacobian of SO(3). To first order ``e = [p - p_des; log3(R R_des^T)]``, whose
rate is the twist difference ``J_i v_i - G_i^T xdot_o`` (2.31), (2.35): the Baumgarte terms
of the dynamics act on it. The **residual** is its Euclidean norm
``||e||_2 = ||log6(oMdes^-1 oMee)||_2`` (m and rad mixed; the rotation preserves it), the
number scenarios, trajectories and :class:`IKResult` report. Both are independent of the
frame o: a change of world rotates e and keeps the residual.

**Inverse kinematics.** :func:`solve_ik` is damped least squares (Wampler 1986; Nakamura &
Hanafusa 1986) with the error-dependent damping of Levenberg-Marquardt,
``mu = MU0 + MU_SCALE ||e||^2`` (Sugihara 2011), on ``log6(oMdes^-1 oMee)`` with its exact
Jacobian ``Jlog6 J_LOCAL``, as in Pinocchio's own example ``examples/inverse-kinematics.py``
(CLIK on log6). That is the closure error seen in the EE-side axes: R_des is orthogonal,
so the step ``dq = -J^T (J J^T + mu I)^-1 e`` is the same in either axes. Seeded random
restarts draw valid configurations within the joint limits.

References
----------
C. W. Wampler, "Manipulator inverse kinematic solutions based on vector formulations and
damped least-squares methods", IEEE Trans. SMC 16(1), 1986.
Y. Nakamura, H. Hanafusa, "Inverse kinematic solutions with singularity robustness for robot
manipulator control", J. Dyn. Sys. Meas. Control 108(3), 1986.
T. Sugihara, "Solvability-unconcerned inverse kinematics by the Levenberg-Marquardt method",
IEEE Trans. Robotics 27(5), 2011.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pinocchio as pin
from scipy.linalg.lapack import dposv

MU0 = 1e-10          # floor of the LM damping added to J J^T (J's units squared)
MU_SCALE = 1e-3      # damping per squared residual
RANDOM_SPAN = np.pi  # restart range, rad, for joints without finite limits
_EYE6 = np.eye(6)
_LOCAL = pin.ReferenceFrame.LOCAL


@dataclass(frozen=True)
class IKResult:
    """Result of :func:`solve_ik` (and :meth:`coop_pin.model.arm.Arm.inverse_kinematics`).

    Attributes
    ----------
    q : ndarray, shape (nq,)    the configuration reached, rad
    residual : float            ``||e||_2`` at ``q`` (m and rad mixed), see the module docstring
    iterations : int            LM steps taken in the run that produced ``q``
    success : bool              ``residual <= tol``
    """

    q: np.ndarray
    residual: float
    iterations: int
    success: bool


def closure_error(oMee: pin.SE3, oMdes: pin.SE3) -> np.ndarray:
    """Closure error ``e = blockdiag(R_des, R_des) log6(oMdes^-1 oMee)``, shape (6,), [m; rad].

    ``[V(phi)^-1 (p - p_des); log3(R R_des^T)]`` in the axes of frame o (the world): see the
    module docstring. Zero iff ``oMee == oMdes``; ``np.linalg.norm`` of it is the residual.
    """
    xi = pin.log6(oMdes.actInv(oMee)).vector           # in the desired frame's axes
    R = oMdes.rotation
    return np.concatenate([R @ xi[:3], R @ xi[3:]])


def closure_residual(oMee: pin.SE3, oMdes: pin.SE3) -> float:
    """``||closure_error(oMee, oMdes)||_2 = ||log6(oMdes^-1 oMee)||_2`` (m and rad mixed)."""
    xi = pin.log6(oMdes.actInv(oMee)).vector
    return math.sqrt(xi @ xi)


def solve_ik(arm, oMdes: pin.SE3, q0, tol: float = 1e-12, max_iter: int = 200, restarts: int = 0, seed: int = 0,
             within_limits: bool = True) -> IKResult:
    """Joint configuration of ``arm`` that puts its EE frame at ``oMdes``: damped least squares.

    Parameters
    ----------
    arm : Arm
        Uses ``arm.model``, ``arm.data`` (scratch), ``arm.ee_id``, ``arm.lower``, ``arm.upper``.
    oMdes : pinocchio.SE3
        Desired EE placement in the frame ``arm.model`` is rooted in (the world, docs/conventions.md).
    q0 : ndarray, shape (nq,)
        Start of the first run (clipped to the limits if ``within_limits``).
    tol : float
        Success when the residual ``||e||_2 <= tol`` (m and rad mixed).
    max_iter : int
        LM steps per run.
    restarts : int
        Further runs from configurations drawn by :func:`random_configuration` (generator
        seeded with ``seed``) while no run succeeds; the best run is returned.
    within_limits : bool
        Clip every iterate to ``[arm.lower, arm.upper]``. ``False`` keeps the plain iteration
        (a projection of a simulated state, which need not respect the limits).

    Returns
    -------
    IKResult
        Of the first successful run, else of the run with the smallest residual.
    """
    q = np.array(q0, dtype=float)
    if within_limits:
        q = np.clip(q, arm.lower, arm.upper)
    best, rng = None, None
    for _ in range(restarts + 1):
        res = _lm_run(arm, oMdes, q, tol, max_iter, within_limits)
        if best is None or res.residual < best.residual:
            best = res
        if res.success:
            break
        rng = np.random.default_rng(seed) if rng is None else rng
        q = random_configuration(arm, rng)
    return best


def _lm_run(arm, oMdes: pin.SE3, q: np.ndarray, tol: float, max_iter: int, within_limits: bool) -> IKResult:
    """One Levenberg-Marquardt run from ``q`` (see the module docstring)."""
    model, data, f = arm.model, arm.data, arm.ee_id
    for it in range(max_iter):
        desMee, err, residual = _local_error(arm, oMdes, q)
        if residual <= tol:
            return IKResult(q, residual, it, True)
        J = pin.Jlog6(desMee) @ pin.getFrameJacobian(model, data, f, _LOCAL)
        _c, x, _info = dposv(J @ J.T + (MU0 + MU_SCALE * residual * residual) * _EYE6, err)
        q = pin.integrate(model, q, -J.T @ x)
        if within_limits:
            q = np.clip(q, arm.lower, arm.upper)
    residual = _local_error(arm, oMdes, q)[2]
    return IKResult(q, residual, max_iter, residual <= tol)


def _local_error(arm, oMdes: pin.SE3, q: np.ndarray):
    """``desMee``, ``log6(desMee)`` (the closure error in the desired frame's axes) and its norm;
    leaves the joint Jacobians of ``q`` in ``arm.data``."""
    pin.computeJointJacobians(arm.model, arm.data, q)          # forward kinematics and joint Jacobians
    desMee = oMdes.actInv(pin.updateFramePlacement(arm.model, arm.data, arm.ee_id))
    err = pin.log6(desMee).vector
    return desMee, err, math.sqrt(err @ err)


def random_configuration(arm, rng: np.random.Generator) -> np.ndarray:
    """A valid configuration of ``arm.model`` drawn uniformly within its joint limits, shape (nq,).

    Coordinates without finite limits are drawn in ``[-RANDOM_SPAN, RANDOM_SPAN]``, then
    ``pin.normalize`` puts unit-complex or quaternion coordinates (continuous, spherical,
    free-flyer joints) back on their manifold; for revolute joints it changes nothing.
    """
    lower, upper = np.array(arm.lower, float), np.array(arm.upper, float)
    free = ~(np.isfinite(lower) & np.isfinite(upper))
    lower[free], upper[free] = -RANDOM_SPAN, RANDOM_SPAN
    q = rng.uniform(lower, upper)
    return pin.normalize(arm.model, q)
