"""A single true arm tracking a joint trajectory with the robust controller of Lemma 3.

The true arm's joint-space dynamics (2.4), ``ddq = Lambda^-1 (tau - Gamma)`` (Pinocchio's ABA
on the true model), are integrated with classical RK4 at a fixed step
(:func:`coop_pin.sim.integrators.rk4_step_second_order`); the torque is held over each step
(zero-order hold, controller period = step). ``eta = mu - ddq`` (3.77) is recorded at the start
of each step, from the ``ddq`` that is also the step's first RK4 stage, and so is
``dV/dt = 2 e^T Q e_dot`` with ``e_dot = (xi_tilde_dot, xi_dd^d - ddq)`` from the true
acceleration: the Lyapunov rate the design's gain condition bounds, measured without it.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from coop_pin.model.arm import Arm
from coop_pin.robust.controllers import RobustTracker
from coop_pin.sim.integrators import rk4_step_second_order, time_grid


@dataclass
class SineTrajectory:
    """``q_d(t) = q0 + a sin(w t + phase)`` per joint (rad, rad/s, rad/s^2)."""

    q0: np.ndarray
    amplitude: np.ndarray
    omega: np.ndarray
    phase: np.ndarray | float = 0.0

    def __call__(self, t: float):
        s = self.omega * t + self.phase
        a, w = self.amplitude, self.omega
        return self.q0 + a * np.sin(s), a * w * np.cos(s), -a * w**2 * np.sin(s)

    @property
    def acceleration_bound(self) -> float:
        """``Q_M >= sup ||xi_dd^d||`` of (3.74): ``||a w^2||``, rad/s^2."""
        return float(np.linalg.norm(self.amplitude * self.omega**2))


@dataclass
class TrackingRun:
    """Recorded closed loop; arrays have T rows.

    Attributes
    ----------
    t : (T,) s;  q, v : (T, n);  e_norm : (T,) ||(xi_tilde, xi_tilde_dot)||
    eta_norm : (T,) ||eta|| (3.77);  rho : (T,) sliding gain used;  tau : (T, n) N m
    v_dot : (T,) dV/dt of ``V = e^T Q e`` from the true ddq;  e_P : (T,) ``e^T P e``
    in_layer : (T,) bool, inside the boundary layer
    """

    t: np.ndarray
    q: np.ndarray
    v: np.ndarray
    e_norm: np.ndarray
    eta_norm: np.ndarray
    rho: np.ndarray
    tau: np.ndarray
    v_dot: np.ndarray
    e_P: np.ndarray
    in_layer: np.ndarray

    def ultimate(self, after: float) -> float:
        """``max ||e(t)||`` for ``t >= after``: the observed ultimate bound."""
        return float(self.e_norm[self.t >= after].max())


def _ddq(arm: Arm, q, v, tau) -> np.ndarray:
    return pin.aba(arm.model, arm.data, q, v, tau).copy()


def simulate_tracking(true_arm: Arm, controller: RobustTracker, trajectory, duration: float, dt: float,
                      q0=None, v0=None) -> TrackingRun:
    """Integrate ``true_arm`` under ``controller`` tracking ``trajectory(t) -> (qd, vd, ad)``.

    ``duration`` and ``dt`` in s (``dt`` is also the controller period); ``q0``, ``v0`` default
    to the trajectory's start. :class:`~coop_pin.model.errors.InputError` (``name="dt"`` or
    ``"duration"``) unless ``0 < dt <= duration``, both finite.
    """
    times = time_grid(duration, dt)
    qd, vd, _ = trajectory(0.0)
    q = np.array(qd if q0 is None else q0, dtype=float)
    v = np.array(vd if v0 is None else v0, dtype=float)
    rec = {k: [] for k in ("t", "q", "v", "e_norm", "eta_norm", "rho", "tau", "v_dot", "e_P", "in_layer")}
    for k, t in enumerate(times):
        qd, vd, ad = trajectory(t)
        e = np.concatenate([qd - q, vd - v])
        mu = controller.mu(q, v, qd, vd, ad)
        tau = controller.torque(q, v, qd, vd, ad)
        ddq = _ddq(true_arm, q, v, tau)
        eta = mu - ddq  # (3.77)
        v_dot = 2.0 * e @ controller.Q @ np.concatenate([e[len(q):], ad - ddq])
        vals = (t, q, v, np.linalg.norm(e), np.linalg.norm(eta), controller.gain(e), tau, v_dot,
                e @ controller.P @ e, controller.in_layer(q, e))
        for key, val in zip(rec, vals):
            rec[key].append(val)
        if k < len(times) - 1:
            q, v = rk4_step_second_order(lambda x, y, tau=tau: _ddq(true_arm, x, y, tau), q, v, dt, ddq)
    return TrackingRun(**{key: np.array(val) for key, val in rec.items()})
