"""Task-space impedance (2.11) with the geometrically consistent stiffness (2.16), written in
the generic form (2.20)-(2.22).

All quantities are in world axes at the EE origin: pose error ``Delta p = p - p^d``,
``Delta q = q * (q^d)^-1`` (a rotation in world axes), twists ``[v; w]``, wrenches ``[f; t]``
on the end effector.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from functools import cached_property

import numpy as np
import pinocchio as pin

from coop_pin.model.spatial import quat_wxyz
from coop_pin.control.signals import ArmSetpoint

BAD_IMPEDANCE = "impedance parameter {name} must be positive (definite), got {value!r}"


@dataclass(frozen=True)
class ImpedanceParams:
    """Block-diagonal impedance parameters (2.13)-(2.15).

    Attributes
    ----------
    m, d, k : float
        Translational virtual mass (kg), damping (N s/m) and stiffness (N/m).
    inertia : ndarray, shape (3, 3)
        Rotational virtual inertia I_i (kg m^2), world axes, symmetric positive definite.
    delta, kappa : float
        Rotational damping (N m s/rad) and stiffness (N m/rad).
    """

    m: float = 10.0
    d: float = 180.0
    k: float = 300.0
    inertia: np.ndarray = field(default_factory=lambda: 0.5 * np.eye(3))
    delta: float = 10.0
    kappa: float = 50.0

    def __post_init__(self):
        for name in ("m", "d", "k", "delta", "kappa"):
            value = getattr(self, name)
            if not (np.isfinite(value) and value > 0):
                raise ValueError(BAD_IMPEDANCE.format(name=name, value=value))
        inertia = np.asarray(self.inertia, dtype=float)
        if inertia.shape != (3, 3) or not np.allclose(inertia, inertia.T) or np.linalg.eigvalsh(inertia)[0] <= 0:
            raise ValueError(BAD_IMPEDANCE.format(name="inertia", value=self.inertia))
        object.__setattr__(self, "inertia", inertia)

    @cached_property
    def M(self) -> np.ndarray:
        """Virtual inertia M_i of (2.13), shape (6, 6)."""
        return _blocks(self.m * np.eye(3), self.inertia)

    @cached_property
    def M_inv(self) -> np.ndarray:
        """Inverse of M_i, shape (6, 6)."""
        return np.linalg.inv(self.M)

    @cached_property
    def D(self) -> np.ndarray:
        """Damping D_i of (2.14), shape (6, 6)."""
        return _blocks(self.d * np.eye(3), self.delta * np.eye(3))

    @cached_property
    def K(self) -> np.ndarray:
        """Stiffness K_i of (2.15), shape (6, 6) (the small-displacement stiffness of (2.16))."""
        return _blocks(self.k * np.eye(3), self.kappa * np.eye(3))


def _blocks(A: np.ndarray, B: np.ndarray) -> np.ndarray:
    X = np.zeros((6, 6))
    X[:3, :3], X[3:, 3:] = A, B
    return X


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
