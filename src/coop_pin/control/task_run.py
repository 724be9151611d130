"""One call from a scenario and an object task to a checked closed-loop run and its summary.

Shared by the tests, notebook 03, ``coop-pin simulate`` and the benchmark, so that they all
run the same controllers with the same settings. Every setting is validated, and the task is
checked for reachability by inverse kinematics along its path, *before* the simulation starts.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass, field

import numpy as np
import pinocchio as pin

from coop_pin.control.coordination import ObjectCoordinator
from coop_pin.control.feedback_linearization import JointGains
from coop_pin.control.loop import LoopResult, check_loop_settings, run_closed_loop
from coop_pin.control.position_impedance import PositionBasedImpedance
from coop_pin.control.task_space_tracking import TaskGains, TaskSpaceTracking
from coop_pin.control.tasks import check_reachable
from coop_pin.model import checks as check
from coop_pin.model.errors import CoopPinWarning
from coop_pin.model.grasp import kernel_part
from coop_pin.model.impedance_params import ImpedanceParams
from coop_pin.sim.simulator import Simulator

CONTROLLERS = ("position_impedance", "task_tracking")
RATE_PER_BANDWIDTH = 10.0   # control samples per cycle of the fastest closed loop below which a run warns


@dataclass(frozen=True)
class LoopSettings:
    """Controller and plant settings of a cooperative run.

    Where the extension is built, position-based impedance runs each period in one compiled call,
    task tracking takes its model terms from one, the coordinator its setpoints, and the plant
    uses the compiled step for ``method="gauss"`` with ``integrator="euler"`` or ``"rk4"`` (the
    same run to round-off); :func:`coop_pin.reference` around :func:`run_task` (or
    ``COOP_PIN_REFERENCE``) runs the Python references instead (docs/compiled.md).

    Attributes
    ----------
    rate : float
        Control rate, Hz (default 1 kHz, the thesis' T_s = 1 ms).
    controller : {"position_impedance", "task_tracking"}
    kp : float
        Joint PD gain K_P of (2.7) (K_D = 2 sqrt(K_P)) for position-based impedance.
    impedance : ImpedanceParams
        Thesis 3.4.1 values by default.
    task_gains : TaskGains
        For ``controller="task_tracking"``.
    feedforward : str
        Acceleration feed-forward of the position-based impedance (see its module).
    method, integrator, baumgarte, project : plant settings of :class:`~coop_pin.sim.simulator.Simulator`.
    substeps : int
        Plant steps per control period.
    check_regular : bool or None
        The plant's per-step singular-pose test (``Simulator(check_regular=...)``). None (default):
        only where the plant needs it, i.e. ``method="gauss"`` (M^Lambda (2.10) must exist);
        ``"pinocchio"`` and ``"kkt"`` solve through singular poses, so there the test only
        raises, it never changes a result, and skipping it saves about 20 us of the 1 ms
        period. The task's reachability check (:func:`coop_pin.control.tasks.check_reachable`, sigma_min
        >= 0.02 along the path) still runs before the simulation.
    """

    rate: float = 1000.0
    controller: str = "position_impedance"
    kp: float = 1e3
    impedance: ImpedanceParams = field(default_factory=ImpedanceParams)
    task_gains: TaskGains = field(default_factory=TaskGains)
    feedforward: str = "motion"
    method: str = "pinocchio"
    integrator: str = "euler"
    baumgarte: tuple | None = (40.0, 400.0)
    project: bool = False
    substeps: int = 1
    check_regular: bool | None = None

    def check(self, duration: float) -> None:
        """Raise :class:`~coop_pin.model.errors.InputError` for a bad rate, duration, substeps,
        controller name (``name == "controller"``) or joint gain; warn
        (:class:`~coop_pin.model.errors.CoopPinWarning`) for a rate below
        ``RATE_PER_BANDWIDTH`` x :meth:`bandwidth`."""
        check_loop_settings(self.rate, duration, self.substeps)
        check.one_of("controller", self.controller, CONTROLLERS)
        JointGains.critically_damped(self.kp)
        bandwidth = self.bandwidth()
        if self.rate < RATE_PER_BANDWIDTH * bandwidth:
            warnings.warn(CoopPinWarning(
                f"control rate {self.rate:g} Hz is below {RATE_PER_BANDWIDTH:g} x the loop's fastest closed-loop "
                f"frequency {bandwidth:.3g} Hz ({self.controller}): expect large tracking errors and internal "
                f"wrenches; use a rate >= {RATE_PER_BANDWIDTH * bandwidth:.3g} Hz"), stacklevel=2)

    def bandwidth(self) -> float:
        """The fastest closed-loop frequency of these gains, Hz: the largest root magnitude of
        the joint PD s^2 + 2 sqrt(kp) s + kp of (2.7) and of the impedance m s^2 + d s + k,
        J s^2 + delta s + kappa of (2.13) (position-based impedance), or of the task PD
        s^2 + kd s + kp of (2.23) (task tracking), over 2 pi."""
        if self.controller == "task_tracking":
            loops = [(1.0, self.task_gains.kd, self.task_gains.kp)]
        else:
            imp, J = self.impedance, float(np.linalg.eigvalsh(self.impedance.inertia)[0])
            loops = [(1.0, 2.0 * np.sqrt(self.kp), self.kp), (imp.m, imp.d, imp.k), (J, imp.delta, imp.kappa)]
        return max(float(np.max(np.abs(np.roots(c)))) for c in loops) / (2.0 * np.pi)

    def simulator(self, system) -> Simulator:
        """The plant integrator of these settings for ``system``."""
        check = self.method == "gauss" if self.check_regular is None else bool(self.check_regular)
        return Simulator(system, method=self.method, integrator=self.integrator, baumgarte=self.baumgarte,
                         project=self.project, check_regular=check)


def make_controllers(system, settings: LoopSettings, models=None) -> list:
    """One controller per arm, each owning a copy of its arm (``models`` overrides the dynamic
    model used for feedback linearization, e.g. :func:`~coop_pin.model.perturbation.perturbed_arm` estimates)."""
    dt = 1.0 / settings.rate
    out = []
    for i, arm in enumerate(system.arms):
        own = arm.derived()
        if settings.controller == "task_tracking":
            out.append(TaskSpaceTracking(own if models is None else models[i], settings.task_gains))
            continue
        out.append(PositionBasedImpedance(own, settings.impedance, JointGains.critically_damped(settings.kp), dt,
                                          model=None if models is None else models[i],
                                          feedforward=settings.feedforward))
    return out


def run_task(system, task, duration: float, settings: LoopSettings | None = None, coordinator=None, models=None,
             sensor=None, record_every: int = 1, progress: bool | None = None, reachability: bool = True,
             observer=None, wrench_filter=None, plant=None) -> LoopResult:
    """Check everything, then run ``task`` on ``system`` in the closed loop.

    Parameters
    ----------
    coordinator : ObjectCoordinator, optional
        Defaults to one with the system's true object and grasps (exact knowledge).
    reachability : bool
        Run :func:`coop_pin.control.tasks.check_reachable` first (raises before any simulation).
    observer : callable, optional
        Per-instant hook of :func:`coop_pin.control.loop.run_closed_loop`.
    wrench_filter : callable, optional
        F/T filter of :func:`coop_pin.control.loop.run_closed_loop`.
    plant : Plant, optional
        Another plant than the settings' Simulator (e.g.
        :class:`coop_pin.interop.mujoco.plant.MujocoPlant`); the settings' plant options are then unused.
    """
    settings = LoopSettings() if settings is None else settings
    settings.check(duration)
    if reachability:
        check_reachable(system, task)
    coordinator = ObjectCoordinator.from_system(system, task) if coordinator is None else coordinator
    return run_closed_loop(system, coordinator, make_controllers(system, settings, models), duration,
                           rate=settings.rate, substeps=settings.substeps, sensor=sensor,
                           simulator=settings.simulator(system) if plant is None else plant,
                           record_every=record_every, progress=progress, observer=observer,
                           wrench_filter=wrench_filter)


@dataclass(frozen=True)
class RunSummary:
    """Headline numbers of a run (all maxima over the recorded samples).

    Attributes
    ----------
    position_error_peak, position_error_final : float     |p_o - p_o^d|, m
    orientation_error_peak, orientation_error_final : float   angle of R_o R_o^d^T, rad
    internal_force_peak, internal_torque_peak : float
        Largest component of the Ker(G) part ``(I - G^+ G) h`` of the EE wrenches, N and N m.
    residual_peak : float         grasp closure residual, m and rad
    wall_time, realtime_factor : float
    """

    position_error_peak: float
    position_error_final: float
    orientation_error_peak: float
    orientation_error_final: float
    internal_force_peak: float
    internal_torque_peak: float
    residual_peak: float
    wall_time: float
    realtime_factor: float


def pose_errors(result: LoopResult) -> tuple[np.ndarray, np.ndarray]:
    """Object position (m) and orientation (rad) errors against the desired pose, shape (T,) each
    (:func:`object_pose_errors` of the recorded and the desired object poses)."""
    return object_pose_errors(result.trajectory.object_pose, result.object_pose_desired)


def object_pose_errors(object_pose, desired) -> tuple[np.ndarray, np.ndarray]:
    """Position and orientation errors of object poses against desired ones.

    Parameters
    ----------
    object_pose : array_like, shape (T, 7)
        ``wMo`` per sample as Pinocchio's XYZQUAT ``[p; x, y, z, w]``, world axes, m.
    desired : array_like, shape (T, 7) or (7,)
        The desired pose per sample, or one for every sample (a hold), same layout.

    Returns
    -------
    dp, da : ndarray, shape (T,)
        ``||p - p_d||`` (m) and ``||log3(R R_d^T)||`` (rad).
    """
    P = np.asarray(object_pose, dtype=float)
    D = np.broadcast_to(np.asarray(desired, dtype=float), P.shape)
    dp = np.linalg.norm(P[:, :3] - D[:, :3], axis=1)
    da = np.array([np.linalg.norm(pin.log3(_rot(a) @ _rot(b).T)) for a, b in zip(P, D)])
    return dp, da


def _rot(xyzquat) -> np.ndarray:
    return pin.Quaternion(np.asarray(xyzquat[3:])).toRotationMatrix()


def kernel_wrenches(system, result: LoopResult) -> np.ndarray:
    """Ker(G) part ``(I - G^+ G) h`` of the true EE wrenches, shape (T, N, 6) (Theorem 1)."""
    out = np.empty_like(result.trajectory.wrenches)
    for k, (q, h) in enumerate(zip(result.trajectory.q, result.trajectory.wrenches)):
        G = system.grasp_matrix([qi[:arm.nq] for arm, qi in zip(system.arms, q)])
        out[k] = kernel_part(G, h.ravel()).reshape(-1, 6)
    return out


def summarize(system, result: LoopResult) -> RunSummary:
    """The :class:`RunSummary` of ``result``."""
    dp, da = pose_errors(result)
    h_int = kernel_wrenches(system, result)
    return RunSummary(float(dp.max()), float(dp[-1]), float(da.max()), float(da[-1]),
                      float(np.abs(h_int[:, :, :3]).max()), float(np.abs(h_int[:, :, 3:]).max()),
                      float(result.trajectory.residual.max()), result.wall_time, result.realtime_factor)
