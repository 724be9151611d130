"""Task-space tracking control (2.23) with the physical inertia M^Lambda (2.10).

The law ``h^Sigma = M^Lambda [xdd^d - K_D (xd - xd^d) - K_P Delta x]`` (2.23) is realized by
feedback linearization in task space [35]:

    tau = J^T M^Lambda (a - Jdot v - J Lambda^-1 tau_0) + tau_0 + Gamma - J^T h^d,
    a = xdd^d - K_D (xd - xd^d) - K_P Delta x,

with ``tau_0`` a posture torque that the dynamically consistent projector removes from the
EE (``J Lambda^-1 N^T tau_0 = 0``, (3.82)). With an exact model the arm then obeys the generic
form (2.20) with the physical inertia, ``M^Lambda xdd = h^Sigma - h^d + h`` (h^d = 0 gives
(2.23) exactly). As in (2.23), the rotational part of ``Delta x`` is ``Delta eps`` of (2.16),
about half the rotation angle, so K_P acts on theta/2 for rotations.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from coop_pin.control.impedance_laws import pose_error
from coop_pin.control.linalg import solve_small
from coop_pin.control.signals import ArmMeasurement, ArmSetpoint
from coop_pin.dynamics.compiled import arm_kernel
from coop_pin.kernels import compiled
from coop_pin.model.arm import Arm
from coop_pin.model.errors import InputError


@dataclass(frozen=True)
class TaskGains:
    """Scalar gains K_P = kp I_6, K_D = kd I_6 of (2.23) (1/s^2, 1/s) and the posture PD."""

    kp: float = 400.0
    kd: float = 40.0
    posture_kp: float = 10.0
    posture_kd: float = 2.0 * np.sqrt(10.0)

    def __post_init__(self):
        for name in ("kp", "kd"):
            value = getattr(self, name)
            if not (np.isfinite(value) and value > 0):
                raise InputError(name, value, "a finite number > 0")


class TaskSpaceTracking:
    """Task-space PD tracking with feedback linearization (2.23) of one arm.

    The per-period terms (EE pose, J, Jdot v, Lambda, Gamma) come from one call of the compiled
    kernel ``"arm_terms"`` (:func:`coop_pin.dynamics.compiled.arm_kernel`), made at :meth:`reset`,
    in the periods where :func:`coop_pin.kernels.compiled` allows it both at that reset and then;
    else from the Python reference, :meth:`reference_terms` (:func:`coop_pin.reference`).

    Parameters
    ----------
    arm : Arm
        The controller's own model (kinematics and Lambda_hat, Gamma_hat; its Pinocchio data
        is used as scratch, so give the controller its own copy, :meth:`Arm.derived`).
    gains : TaskGains
    wrench_feedforward : bool
        Add ``-J^T h^d`` so the arm also supplies its share of the object load (3.16).
    """

    def __init__(self, arm: Arm, gains: TaskGains | None = None, wrench_feedforward: bool = True):
        self.arm = arm
        self._zero = np.zeros(arm.nv)
        self.gains = TaskGains() if gains is None else gains
        self.wrench_feedforward = bool(wrench_feedforward)
        self.rest = self._kernel = None

    def reset(self, q0, v0=None) -> None:
        """Hold the posture at ``q0`` in the null space."""
        self.rest = np.array(q0, dtype=float)
        self._kernel = arm_kernel(self.arm) if compiled("arm_terms") else None

    def reference_terms(self, q, v):
        """``(wMee, J, Jdot v, Lambda, Gamma)`` at ``(q, v)`` (world axes at the EE origin, (2.3),
        (2.4)) from :class:`Arm`'s methods: the reference of the compiled ``terms``."""
        wMee, J, bias = self.arm.ee_state(q, v, self._zero)
        return wMee, J, bias, self.arm.joint_inertia(q), self.arm.nonlinear_effects(q, v)

    def task_acceleration(self, wMee, twist, sp: ArmSetpoint) -> np.ndarray:
        """``a = xdd^d - K_D (xd - xd^d) - K_P Delta x`` of (2.23), shape (6,)."""
        g = self.gains
        return sp.acceleration - g.kd * (twist - sp.twist) - g.kp * pose_error(wMee, sp.pose).vector

    def __call__(self, meas: ArmMeasurement, sp: ArmSetpoint) -> np.ndarray:
        """Joint torques, shape (nv,), N m."""
        if self.rest is None:
            self.reset(meas.q)
        q, v, g = meas.q, meas.v, self.gains
        if self._kernel is not None and compiled("arm_terms"):
            t = self._kernel.terms(q, v)                                        # the extension's ArmTerms record
            wMee, J, bias, Lam, Gam = t.wMee, t.J, t.Jdot_v, t.Lambda, t.Gamma
        else:
            wMee, J, bias, Lam, Gam = self.reference_terms(q, v)
        a = self.task_acceleration(wMee, J.dot(v), sp)
        tau0 = -g.posture_kp * (q - self.rest) - g.posture_kd * v
        X = solve_small(Lam, np.column_stack([J.T, tau0]))                         # Lambda^-1 [J^T, tau_0]
        h_cmd = solve_small(J.dot(X[:, :6]), a - bias - J.dot(X[:, 6]))            # M^Lambda (...), (2.10)
        if self.wrench_feedforward:
            h_cmd = h_cmd - sp.wrench
        return J.T.dot(h_cmd) + tau0 + Gam
