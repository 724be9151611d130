"""The experiment of Section 3.4.1 on simulated real arms: a disturbance wrench pushes the
object of a cooperative system whose arms run the control package's impedance controllers
(position-based impedance, (2.11) + (2.17) + (2.5)/(2.7)) while a hold task keeps the
desired object pose constant and compensates the object's gravity (h_o^d = h_g).

The plant simulator has no external object wrench, so :class:`PushedSimulator` applies the
disturbance through arm 1: for rigid grasps (Assumption 2) a wrench ``h_tilde_o`` on the
object COM does the same virtual work as ``h_tilde_1 = [f; t - r_1 x f]`` on end effector 1
(3.69), i.e. the joint torques ``J_1^T h_tilde_1``; the motion is identical and the wrist
sensor of arm 1, between end effector and object, reads the constraint wrench plus
``h_tilde_1``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from ..control.coordination import ObjectCoordinator
from ..control.experiment import LoopSettings, make_controllers
from ..control.loop import ForceTorqueSensor, LoopResult, run_closed_loop
from ..simulate import Simulator
from ..tasks import make_task
from . import _validate as check

BAD_VIA = "via = {via} must name an arm in [0, {N})"


class PushedSimulator(Simulator):
    """:class:`coop_pin.simulate.Simulator` with a disturbance wrench on the object COM.

    Parameters
    ----------
    system : CooperativeSystem
    wrench_fn : callable ``t -> (6,)``
        ``h_tilde_o = [f; t]`` about the object COM, world axes (N, N m); held over each step.
    via : int
        The arm whose joints carry the push (any arm gives the same motion).
    **kwargs
        Passed to :class:`~coop_pin.simulate.Simulator`.
    """

    def __init__(self, system, wrench_fn, via: int = 0, **kwargs):
        super().__init__(system, **kwargs)
        if not 0 <= via < system.N:
            raise ValueError(BAD_VIA.format(via=via, N=system.N))
        self.wrench_fn, self.via, self.t = wrench_fn, via, 0.0

    def _push(self, q):
        h = check.array("wrench_fn(t)", self.wrench_fn(self.t), (6,))
        i, arm = self.via, self.system.arms[self.via]
        r_i = arm.ee_pose(q[i]).translation - self.system.object_pose(q).translation
        h_i = np.concatenate([h[:3], h[3:] - np.cross(r_i, h[:3])])   # the same wrench about EE i
        return h_i, arm.jacobian(q[i]).T @ h_i

    def dynamics(self, q, v, tau):
        """Constrained dynamics with the push; ``wrenches`` are what the wrist sensors read."""
        h_i, tau_i = self._push(q)
        tau = list(tau)
        tau[self.via] = tau[self.via] + tau_i
        cd = super().dynamics(q, v, tau)
        cd.wrenches = cd.wrenches.copy()
        cd.wrenches[self.via] = cd.wrenches[self.via] + h_i
        return cd

    def step(self, q, v, tau, dt: float):
        """:meth:`Simulator.step` at the current push time, which then advances by dt."""
        out = super().step(q, v, tau, dt)
        self.t += dt
        return out


@dataclass(frozen=True)
class ArmPushRecord:
    """A pushed closed-loop run, sampled at the control instants (T samples).

    Attributes
    ----------
    t : ndarray, shape (T,)
    wrench : ndarray, shape (T, 6)
        The applied ``h_tilde_o`` (held from each instant), N and N m.
    pose_error : ndarray, shape (T, 6)
        ``[p_o - p_o^d; log3(R_o R_o^d^T)]``, m and rad, world axes.
    loop : LoopResult
    """

    t: np.ndarray
    wrench: np.ndarray
    pose_error: np.ndarray
    loop: LoopResult


def push_arms(system, wrench, rate: float, settings: LoopSettings | None = None,
              sensor: ForceTorqueSensor | None = None) -> ArmPushRecord:
    """Hold the object of ``system`` at its initial pose and push it with sampled wrenches.

    Parameters
    ----------
    system : CooperativeSystem
    wrench : ndarray, shape (T, 6)
        ``h_tilde_o`` at the control instants ``k / rate`` (e.g. :func:`push_disturbance`).
    rate : float
        Control rate, Hz; ``settings.rate`` is replaced by it.
    settings : LoopSettings, optional
        Controller and plant settings (thesis 3.4.1 impedance gains by default).
    sensor : ForceTorqueSensor, optional
        Wrist F/T noise seen by the controllers.
    """
    wrench = check.array("wrench", wrench, (None, 6))
    settings = LoopSettings(rate=rate) if settings is None else LoopSettings(**{**settings.__dict__, "rate": rate})
    duration = (len(wrench) - 1) / rate
    settings.check(duration)
    wMo_d = system.object_pose0
    sim = PushedSimulator(system, lambda t: wrench[min(int(round(t * rate)), len(wrench) - 1)],
                          method=settings.method, integrator=settings.integrator, baumgarte=settings.baumgarte,
                          project=settings.project)
    coordinator = ObjectCoordinator.from_system(system, make_task("hold", wMo_d, T=duration))
    loop = run_closed_loop(system, coordinator, make_controllers(system, settings), duration, rate=rate,
                           substeps=settings.substeps, sensor=sensor, simulator=sim)
    P = loop.trajectory.object_pose
    err = np.array([np.concatenate([p[:3] - wMo_d.translation,
                                    pin.log3(pin.Quaternion(p[3:]).toRotationMatrix() @ wMo_d.rotation.T)])
                    for p in P])
    return ArmPushRecord(loop.trajectory.t, wrench[:len(P)], err, loop)
