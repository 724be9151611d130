"""The experiment of Section 3.4.1 on simulated real arms: a disturbance wrench pushes the
object of a cooperative system whose arms run the control package's impedance controllers
(position-based impedance, (2.11) + (2.17) + (2.5)/(2.7)) while a hold task keeps the
desired object pose constant and compensates the object's gravity (h_o^d = h_g).

The push is the plant's external object wrench ``h_tilde_o`` of (2.25)
(:class:`coop_pin.sim.simulator.Simulator` ``object_wrench``), applied at the object COM; the wrist
sensors read the constraint wrenches between end effectors and object.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from coop_pin.control.coordination import ObjectCoordinator
from coop_pin.control.loop import ForceTorqueSensor, LoopResult, run_closed_loop
from coop_pin.control.task_run import LoopSettings, make_controllers
from coop_pin.control.tasks import make_task
from coop_pin.model import checks as check
from coop_pin.sim.simulator import Simulator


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
    sim = Simulator(system, method=settings.method, integrator=settings.integrator, baumgarte=settings.baumgarte,
                    project=settings.project,
                    object_wrench=lambda t: wrench[min(int(round(t * rate)), len(wrench) - 1)])
    coordinator = ObjectCoordinator.from_system(system, make_task("hold", wMo_d, T=duration))
    loop = run_closed_loop(system, coordinator, make_controllers(system, settings), duration, rate=rate,
                           substeps=settings.substeps, sensor=sensor, simulator=sim)
    P = loop.trajectory.object_pose
    err = np.array([np.concatenate([p[:3] - wMo_d.translation,
                                    pin.log3(pin.Quaternion(p[3:]).toRotationMatrix() @ wMo_d.rotation.T)])
                    for p in P])
    return ArmPushRecord(loop.trajectory.t, wrench[:len(P)], err, loop)
