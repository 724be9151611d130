"""Wrench observer of the closed chain: the EE wrenches from the cooperative system's dynamics
model and every arm's measurements, corrected by the wrist F/T readings, fed back to the
impedance controllers instead of the raw readings.

Beyond the thesis (docs/estimation.md, "F/T noise in the force loop"). The impedance (2.11) of
every arm feeds back its own F/T reading ``h_i``. In the directions of Ker(G) (3.10) the rigid
grasp makes the arms' force loops regulate the *measured* internal wrench: the true internal
wrench follows minus the sensor noise in the loop's band, so no filter of the readings alone
can take it much below the noise (a first-order low-pass of time constant T leaves
``sigma sqrt(dt / 2T)`` of a white noise of std ``sigma`` sampled every ``dt``).

The wrenches a rigidly held object exerts are no independent signals, though: given every arm's
joint state and the torques it applies, the closed chain's dynamics (Gauss' principle (2.47),
with the coordinator's object model and grasp estimates) determine them. So

    h_hat = h^m(q, v, tau) + P_ext d_ext + P_int d_int,   d = h_meas - h^m,

with ``h^m`` the EE wrenches of (2.47) at the measured joints and the torques held over the
last period (no F/T noise in it), ``P_ext = G^+ G`` and ``P_int = I - G^+ G`` the projections
onto Im(G^T) and Ker(G) (3.15), and ``d_ext``, ``d_int`` first-order low-passes (the
steady-state Kalman filter of a random walk in white noise; gain ``1 - exp(-dt / T)`` per
period) of the two parts of the model's residual: ``time_constant`` (short) for the part an
external wrench on the object would show (so the object keeps the impedance's response to it,
delayed by about that time), ``internal_time_constant`` (long) for the Ker(G) part, which
corrects the model's internal wrenches for model error only. At constant wrenches ``h_hat``
equals the readings' mean: the impedance's static behaviour is unchanged.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from coop_pin.control.signals import ArmMeasurement
from coop_pin.dynamics.system import CooperativeSystem
from coop_pin.model import checks as check
from coop_pin.model.grasp import grasp_pinv


class ObjectWrenchFilter:
    """F/T readings, joint states and applied torques of all arms -> the wrenches ``h_hat`` of
    the module docstring, one per arm (world axes at the EE origin, N and N m).

    Parameters
    ----------
    arms : list of N Arm
        The controllers' models of the arms (kinematics and dynamics).
    coordinator : ObjectCoordinator
        Its object model (mass, inertia), gravity and current grasp estimates ``oMee_i``, read
        at every call (grasps set by an adaptive observer are used from the next period on).
    dt : float
        Control period, s.
    time_constant : float
        Of the low-pass on the Im(G^T) part of the residual, s.
    internal_time_constant : float
        Of the low-pass on its Ker(G) part, s.
    """

    def __init__(self, arms, coordinator, dt: float, time_constant: float = 0.2, internal_time_constant: float = 60.0):
        self.arms, self.coordinator = list(arms), coordinator
        self.dt = check.positive_number("dt", dt, "s")
        gains = [1.0 - np.exp(-self.dt / check.positive_number(name, T, "s"))
                 for name, T in (("time_constant", time_constant), ("internal_time_constant", internal_time_constant))]
        self.gain_ext, self.gain_int = gains
        self.model, self._grasps_of, self.d_ext, self.d_int, self._last = None, None, None, None, None

    def __call__(self, measurements: list[ArmMeasurement], tau) -> list[ArmMeasurement]:
        """The measurements with each wrench replaced by ``h_hat``; ``tau``: the torques (list of
        (nv_i,), N m) held over the period that ended at this instant.

        ``h^m`` is the model at the state the readings were taken in (the last period's start,
        under ``tau``; at the first call, this instant's state), so without noise and with an
        exact model ``h_hat`` is the reading itself.
        """
        model = self._model()
        state = [[m.q for m in measurements], [m.v for m in measurements]]
        then, self._last = (state if self._last is None else self._last), state
        h_model = model.constrained_dynamics(*then, tau).wrenches
        G = model.grasp_matrix(then[0])
        resid = (np.array([m.wrench for m in measurements]) - h_model).ravel()
        ext = grasp_pinv(G).dot(G.dot(resid))                                 # P_ext d
        if self.d_ext is None:                                                # the model trusted at the start
            self.d_ext, self.d_int = np.zeros_like(resid), np.zeros_like(resid)
        self.d_ext = self.d_ext + self.gain_ext * (ext - self.d_ext)
        self.d_int = self.d_int + self.gain_int * (resid - ext - self.d_int)
        h_hat = h_model + (self.d_ext + self.d_int).reshape(-1, 6)
        return [m._replace(wrench=h) for m, h in zip(measurements, h_hat)]

    def _model(self) -> CooperativeSystem:
        """The chain of the controllers' arms with the coordinator's object and current grasps
        (rebuilt when the coordinator's grasp estimates change, which restarts the Ker(G) correction)."""
        c = self.coordinator
        if self._grasps_of is not c.o_r:
            grasps = [pin.SE3(R, r) for R, r in zip(c.o_R, c.o_r)]
            self.model = CooperativeSystem(self.arms, c.object, grasps, gravity=c.gravity)
            self._grasps_of = c.o_r
            if self.d_int is not None:
                self.d_int[:] = 0.0                       # the old model's Ker(G) error: not the new one's
        return self.model
