"""Position-based impedance (admittance) control of one arm, thesis section 2.1.2.

At every control instant (period ``dt``) the controller

1. evaluates the impedance (2.11) at the commanded pose ``x* = Phi(xi*)`` with the measured
   wrench h: ``xdd* = xdd^d + M^-1 (h - h^d - D (xd* - xd^d) - h^K(x*, x^d))``;
2. maps it to joint space with (2.17):
   ``xidd* = J^+ (xdd* - Jdot xid*) + (I - J^+ J) xidd*0`` at ``xi*``, with the null-space
   acceleration ``xidd*0 = -k_n (xi* - xi_rest) - d_n xid*`` (posture) and J^+ the
   Moore-Penrose or the dynamically consistent inverse;
3. tracks ``(xi*, xid*, xidd*)`` with feedback linearization (2.5) and the PD law (2.7), with the
   feed-forward ``tau^d = -J^T h^d`` of the expected EE wrench (2.9);
4. integrates ``xi*`` over ``dt`` (semi-implicit Euler).

Keeping the commanded state in joint space makes ``x* = Phi(xi*)`` hold by construction (2.18),
so the commanded pose cannot drift from the commanded joints.

Acceleration feed-forward in (2.7). ``xidd*`` contains ``J^+ M^-1 (h - h^d)``, a direct
feedthrough of the F/T reading, which in a sampled loop is one period old. Fed forward through
ideal feedback linearization, a rigid grasp turns it into the recursion
``h_int,k ~ -(M^Lambda / M) h_int,k-1`` for internal wrenches, which diverges when the physical
inertia exceeds the virtual one (the Panda beam grasp has M^Lambda_yy = 10.4 kg against the
thesis' m = 10 kg). ``feedforward="motion"`` (default) therefore feeds forward ``xidd*`` without
that term (it still enters ``xi*``, ``xid*`` through the integration); ``"full"`` is (2.7)
verbatim with ``xidd^d = xidd*``; ``"none"`` is a pure PD on ``(xi*, xid*)``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from coop_pin.control.feedback_linearization import JointGains, feedback_linearization, joint_pd
from coop_pin.control.impedance_laws import stiffness_wrench
from coop_pin.control.linalg import solve_small
from coop_pin.control.signals import ArmMeasurement, ArmSetpoint
from coop_pin.dynamics.compiled import position_impedance_kernel
from coop_pin.kernels import compiled
from coop_pin.model import checks as check
from coop_pin.model.arm import Arm
from coop_pin.model.impedance_params import ImpedanceParams
from coop_pin.sim.integrators import check_dt, semi_implicit_euler_step

JACOBIAN_INVERSES = ("pinv", "dynamic")
FEEDFORWARDS = ("motion", "full", "none")


@dataclass(frozen=True)
class NullspacePosture:
    """Null-space acceleration of (2.17): ``xidd*0 = -k (xi* - rest) - d xid*`` (1/s^2, 1/s)."""

    k: float = 10.0
    d: float = 2.0 * np.sqrt(10.0)

    def __call__(self, q, v, rest) -> np.ndarray:
        return -self.k * (q - rest) - self.d * v


class PositionBasedImpedance:
    """Admittance (2.11) + inverse kinematics (2.17) + joint tracking (2.5)/(2.7) of one arm.

    With a :class:`NullspacePosture`, each period runs in one call of the compiled kernel
    ``"position_impedance"`` (:func:`coop_pin.dynamics.compiled.position_impedance_kernel`, made at
    :meth:`reset` from the settings then: it copies ``arm``'s and ``model``'s Pinocchio models) in
    the periods where :func:`coop_pin.kernels.compiled` allows it both at that reset and then; else
    the Python code of this class, the reference (:func:`coop_pin.reference`). The two agree to
    round-off (tests/test_compiled_control.py).

    Parameters
    ----------
    arm : Arm
        The controller's own kinematic model (its Pinocchio data is used as scratch: give the
        controller its own copy, :meth:`Arm.derived`).
    params : ImpedanceParams
        Virtual inertia, damping and stiffness.
    gains : JointGains
        PD gains of (2.7).
    dt : float
        Control period, s.
    model : Arm, optional
        Dynamic model for Lambda_hat, Gamma_hat in (2.5); defaults to ``arm`` (ideal
        feedback linearization if ``arm`` is exact).
    jacobian_inverse : {"pinv", "dynamic"}
        J^+ in (2.17): Moore-Penrose, or dynamically consistent (3.82) with ``model``.
    nullspace : NullspacePosture
        Null-space acceleration; its rest posture is the configuration at :meth:`reset`.
    wrench_feedforward : bool
        Add ``tau^d = -J^T h^d`` (2.9).
    feedforward : {"motion", "full", "none"}
        Acceleration feed-forward ``xidd^d`` of (2.7) (module docstring).
    """

    def __init__(self, arm: Arm, params: ImpedanceParams, gains: JointGains, dt: float, model: Arm | None = None,
                 jacobian_inverse: str = "pinv", nullspace: NullspacePosture | None = None,
                 wrench_feedforward: bool = True, feedforward: str = "motion"):
        check.one_of("jacobian_inverse", jacobian_inverse, JACOBIAN_INVERSES)
        self.feedforward = check.one_of("feedforward", feedforward, FEEDFORWARDS)
        self.arm, self.params, self.gains, self.dt = arm, params, gains, check_dt(dt)
        self.model = arm if model is None else model
        self.jacobian_inverse = jacobian_inverse
        self.nullspace = NullspacePosture() if nullspace is None else nullspace
        self.wrench_feedforward = bool(wrench_feedforward)
        self.q_cmd = self.v_cmd = self.a_cmd = self.rest = None
        self._kernel = None

    def reset(self, q0, v0=None) -> None:
        """Start the commanded joint state at the measured state (no initial jump)."""
        self.q_cmd = np.array(q0, dtype=float)
        self.v_cmd = np.zeros(self.arm.nv) if v0 is None else np.array(v0, dtype=float)
        self.a_cmd = np.zeros(self.arm.nv)
        self.rest = self.q_cmd.copy()
        use = compiled("position_impedance") and type(self.nullspace) is NullspacePosture
        self._kernel = position_impedance_kernel(
            self.arm, self.model, self.params, self.gains, self.nullspace, self.dt,
            self.feedforward, self.jacobian_inverse == "dynamic",
            self.wrench_feedforward) if use else None

    def commanded_pose(self):
        """The commanded EE placement x* = Phi(xi*), world."""
        return self.arm.ee_pose(self.q_cmd)

    def __call__(self, meas: ArmMeasurement, sp: ArmSetpoint) -> np.ndarray:
        """Joint torques for this control instant, shape (nv,), N m; advances x* by dt."""
        if self.q_cmd is None:
            self.reset(meas.q, meas.v)
        if self._kernel is not None and compiled("position_impedance"):
            out = self._kernel.period(meas.q, meas.v, meas.wrench, sp.pose, sp.twist, sp.acceleration, sp.wrench,
                                      self.q_cmd, self.v_cmd, self.rest)
            self.a_cmd, self.q_cmd, self.v_cmd = out.a_cmd, out.q_cmd, out.v_cmd
            return out.tau
        a_cmd, a_wrench = self._commanded_acceleration(meas.wrench, sp)
        a_ff = a_cmd - a_wrench if self.feedforward == "motion" else a_cmd if self.feedforward == "full" else 0.0
        mu = joint_pd(meas.q, meas.v, self.q_cmd, self.v_cmd, a_ff, self.gains)
        tau_d = -self.arm.jacobian(meas.q).T.dot(sp.wrench) if self.wrench_feedforward else None
        tau = feedback_linearization(self.model, meas.q, meas.v, mu, tau_d)
        self.a_cmd = a_cmd
        self.q_cmd, self.v_cmd = semi_implicit_euler_step(None, self.q_cmd, self.v_cmd, self.dt, a1=a_cmd)
        return tau

    def _commanded_acceleration(self, wrench, sp: ArmSetpoint):
        """xidd* of (2.17) from the impedance acceleration (2.11) at the commanded state, and
        its part ``J^+ M^-1 (h - h^d)`` driven directly by the wrench reading.

        ``xidd* = xidd*0 + J^+ (xdd* - Jdot xid* - J xidd*0)`` (the same as (2.17)), with
        ``Jdot xid* + J xidd*0`` from the forward kinematics at ``(xi*, xid*, xidd*0)`` and both
        J^+ products from one linear solve with two right-hand sides.
        """
        q, v, p = self.q_cmd, self.v_cmd, self.params
        a0 = self.nullspace(q, v, self.rest)
        wMee, J, acc0 = self.arm.ee_state(q, v, a0)                           # acc0 = Jdot v + J a0
        dh = wrench - sp.wrench                                               # h - h^d
        hK = stiffness_wrench(wMee, sp.pose, p.k, p.kappa)
        x_dd = sp.acceleration + p.M_inv.dot(dh - p.D.dot(J.dot(v) - sp.twist) - hK)   # (2.11)
        rhs = np.empty((6, 2), order="F")
        rhs[:, 0] = x_dd - acc0
        rhs[:, 1] = p.M_inv.dot(dh)
        Jp_rhs = self._apply_inverse(q, J, rhs)
        return a0 + Jp_rhs[:, 0], Jp_rhs[:, 1]

    def _apply_inverse(self, q, J, rhs) -> np.ndarray:
        """``J^+ rhs`` for J^+ of (2.17): Moore-Penrose ``J^T (J J^T)^-1`` or the dynamically
        consistent ``Lambda^-1 J^T (J Lambda^-1 J^T)^-1`` (3.82). (``A.dot(B)`` rather than
        ``A @ B`` throughout the 1 kHz path: half the call overhead on these small arrays.)"""
        W = J.T if self.jacobian_inverse == "pinv" else np.linalg.solve(self.model.joint_inertia(q), J.T)
        return W.dot(solve_small(J.dot(W), rhs))

