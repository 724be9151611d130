"""Task-space impedance (2.11) with the geometrically consistent stiffness (2.16), written in
the generic form (2.20)-(2.22). Its parameters M_i, D_i, K_i (2.13)-(2.15) are one
:class:`coop_pin.model.impedance_params.ImpedanceParams` per end effector.

All quantities are in world axes at the EE origin: pose error ``Delta p = p - p^d``,
``Delta q = q * (q^d)^-1`` (a rotation in world axes), twists ``[v; w]``, wrenches ``[f; t]``
on the end effector.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from coop_pin.control.signals import ArmSetpoint
from coop_pin.model.impedance_params import ImpedanceParams
from coop_pin.model.spatial import quat_wxyz


@dataclass(frozen=True)
class PoseError:
    """Pose difference of (2.16): ``Delta p = p - p^d`` and ``Delta q = q * (q^d)^-1``.

    Attributes
    ----------
    dp : ndarray, shape (3,)
        Position error, world axes, m.
    deta : float
        Scalar part of Delta q, chosen >= 0.
    deps : ndarray, shape (3,)
        Vector part of Delta q, world axes.
    """

    dp: np.ndarray
    deta: float
    deps: np.ndarray

    @property
    def vector(self) -> np.ndarray:
        """``Delta x = [Delta p; Delta eps]`` of (2.23), shape (6,)."""
        return np.concatenate([self.dp, self.deps])


def pose_error(wMee: pin.SE3, wMdes: pin.SE3) -> PoseError:
    """Actual minus desired pose as used in (2.16) and (2.23)."""
    deta, deps = _relative_quaternion(wMee.rotation.dot(wMdes.rotation.T))
    return PoseError(wMee.translation - wMdes.translation, deta, np.array(deps))


def _relative_quaternion(R: np.ndarray) -> tuple[float, list[float]]:
    """Unit quaternion ``(eta >= 0, eps)`` of R as Python floats: ``eta = sqrt(1 + tr R) / 2``
    and ``eps = vee(R - R^T) / (4 eta)``, with Pinocchio's conversion near a half turn.

    Scalar arithmetic on ``R.tolist()``: on a 3 x 3 matrix numpy's per-call overhead costs
    more than the arithmetic (this runs twice per 1 ms control period).
    """
    r = R.tolist()
    tr = r[0][0] + r[1][1] + r[2][2]
    if tr > -0.5:
        eta = 0.5 * math.sqrt(1.0 + tr)
        f = 4.0 * eta
        return eta, [(r[2][1] - r[1][2]) / f, (r[0][2] - r[2][0]) / f, (r[1][0] - r[0][1]) / f]
    w, x, y, z = quat_wxyz(R).tolist()
    return w, [x, y, z]


def stiffness_wrench(wMee: pin.SE3, wMdes: pin.SE3, k: float, kappa: float) -> np.ndarray:
    """Geometrically consistent stiffness h^K(x, x^d) of (2.16), shape (6,), on the EE.

    ``f^K = k Delta p`` and ``t^K = kappa' Delta eps`` with ``kappa' = 2 kappa Delta eta``.
    It is the gradient of the potential ``U = k/2 |Delta p|^2 + 2 kappa |Delta eps|^2`` (3.47)
    with respect to a world-axes displacement of the EE, so ``-h^K`` is the restoring wrench.
    (Scalar arithmetic, as :func:`_relative_quaternion`.)
    """
    deta, (e1, e2, e3) = _relative_quaternion(wMee.rotation.dot(wMdes.rotation.T))
    c = 2.0 * kappa * deta                                                    # kappa'
    x, y, z = (wMee.translation - wMdes.translation).tolist()
    return np.array([k * x, k * y, k * z, c * e1, c * e2, c * e3])


def kinematic_wrench(params: ImpedanceParams, wMee: pin.SE3, twist: np.ndarray, sp: ArmSetpoint) -> np.ndarray:
    """Motion part of the impedance law, h^x = M xdd^d - D (xd - xd^d) - h^K(x, x^d) (2.22).

    Parameters
    ----------
    wMee : pinocchio.SE3
        EE placement x (for position-based impedance the commanded x*).
    twist : ndarray, shape (6,)
        EE twist, world axes.
    sp : ArmSetpoint
        Desired pose, twist and acceleration.
    """
    hK = stiffness_wrench(wMee, sp.pose, params.k, params.kappa)
    return params.M @ sp.acceleration - params.D @ (np.asarray(twist) - sp.twist) - hK


def impedance_sigma(params: ImpedanceParams, wMee: pin.SE3, twist: np.ndarray, sp: ArmSetpoint) -> np.ndarray:
    """h^Sigma = h^x - h^d of (2.21) (no disturbance), so that ``M xdd = h^Sigma + h`` (2.20)."""
    return kinematic_wrench(params, wMee, twist, sp) - sp.wrench


def impedance_acceleration(params: ImpedanceParams, wMee: pin.SE3, twist: np.ndarray, sp: ArmSetpoint,
                           wrench: np.ndarray) -> np.ndarray:
    """EE acceleration imposed by the impedance (2.11), ``M^-1 (h^Sigma + h)`` (2.20), shape (6,).

    Parameters
    ----------
    wrench : ndarray, shape (6,)
        Wrench h on the EE (the F/T measurement), world axes.
    """
    return params.M_inv @ (impedance_sigma(params, wMee, twist, sp) + np.asarray(wrench))
