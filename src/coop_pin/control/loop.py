"""Discrete-time cooperative closed loop: controllers at a fixed rate, zero-order hold, plant
integrated in between by :class:`coop_pin.sim.simulator.Simulator` or any other :class:`Plant`
(e.g. MuJoCo, :class:`coop_pin.interop.mujoco.plant.MujocoPlant`).

At control instant ``t_k = k / rate`` every arm's controller receives only its own
:class:`ArmMeasurement` (joints and wrist F/T) and the setpoint the coordinator sends it, and
returns joint torques. The torques are held for ``1 / rate`` while the plant is integrated
with ``substeps`` simulator steps. The F/T reading at ``t_k`` is the constraint wrench h_i of
the last simulator step (evaluated at that step's start), plus optional Gaussian noise and a
constant bias. At ``t_0`` the reading is the wrench that the static holding torques
``Gamma_i(q0, v0) - J_i^T h_i^d(0)`` would produce (the arms held the object before t = 0).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from typing import Protocol

import numpy as np
import pinocchio as pin

from coop_pin.control.signals import ArmMeasurement
from coop_pin.model.errors import DriftError, InputError
from coop_pin.model.progress import progress_bar
from coop_pin.sim.simulator import Simulator, grasp_residuals
from coop_pin.sim.trajectory import Trajectory, pad_arms, scenario_meta


class Plant(Protocol):
    """What the loop needs of a plant; :class:`~coop_pin.sim.simulator.Simulator` is one.

    ``step(q, v, tau, dt) -> (q_next, v_next, dynamics)`` advances with ``tau`` held for ``dt`` s
    and returns the dynamics at the start state; ``dynamics(q, v, tau)`` evaluates them without
    stepping. A dynamics record has ``wrenches`` (N, 6), h_i on EE i, world axes at the EE
    origin, and ``object_wrench`` (6,) at the object COM, world axes. The attributes go into
    the run's metadata.
    """

    method: str
    integrator: str
    baumgarte: tuple | None
    project: bool
    check_regular: bool

    def step(self, q, v, tau, dt: float): ...

    def dynamics(self, q, v, tau): ...


@dataclass(frozen=True)
class ForceTorqueSensor:
    """Wrist F/T model: ``h_meas = h + bias + noise``, noise ~ N(0, std^2) per component.

    Attributes
    ----------
    noise_std : ndarray, shape (6,) or (N, 6)
        Standard deviations, N and N m.
    bias : ndarray, shape (6,) or (N, 6)
        Constant offsets, N and N m.
    seed : int
    """

    noise_std: np.ndarray = field(default_factory=lambda: np.zeros(6))
    bias: np.ndarray = field(default_factory=lambda: np.zeros(6))
    seed: int = 0

    def checked(self, N: int) -> ForceTorqueSensor:
        """This sensor with noise and bias broadcast to shape (N, 6).

        Raises
        ------
        InputError
            ``name`` = ``"noise_std"`` or ``"bias"``: not finite, not of shape (6,) or (N, 6), or
            a negative standard deviation.
        """
        out = {}
        for name in ("noise_std", "bias"):
            x = np.asarray(getattr(self, name), dtype=float)
            if x.shape not in ((6,), (N, 6)) or not np.all(np.isfinite(x)) or (name == "noise_std" and np.any(x < 0)):
                sign = ", >= 0" if name == "noise_std" else ""
                raise InputError(name, x, f"finite numbers{sign}, shape (6,) or (N, 6) = ({N}, 6)")
            out[name] = np.broadcast_to(x, (N, 6)).copy()
        return ForceTorqueSensor(out["noise_std"], out["bias"], self.seed)


@dataclass
class LoopResult:
    """A closed-loop run, one sample per recorded control instant.

    Attributes
    ----------
    trajectory : Trajectory
        Plant states, true wrenches h_i, residuals (as :func:`coop_pin.sim.simulator.simulate`).
    object_pose_desired : ndarray, shape (T, 7)
        ``wMo^d`` as xyz + quaternion (x, y, z, w).
    tau : ndarray, shape (T, N, n)
        Joint torques held from each instant, N m; n = max_i nv_i, zero-padded like
        ``trajectory.q`` (:func:`coop_pin.sim.trajectory.pad_arms`).
    measured_wrenches : ndarray, shape (T, N, 6)
        F/T readings the controllers saw.
    desired_wrenches : ndarray, shape (T, N, 6)
        h_i^d sent by the coordinator (including the internal wrench command).
    wall_time : float
        Seconds of wall-clock time for the loop.
    """

    trajectory: Trajectory
    object_pose_desired: np.ndarray
    tau: np.ndarray
    measured_wrenches: np.ndarray
    desired_wrenches: np.ndarray
    wall_time: float

    @property
    def realtime_factor(self) -> float:
        """Simulated time over wall time (> 1: faster than real time)."""
        t = self.trajectory.t
        return float((t[-1] - t[0]) / self.wall_time) if self.wall_time > 0 else float("inf")


def check_loop_settings(rate, duration, substeps=1) -> tuple[float, int]:
    """Validate the timing settings; return (control period s, number of control steps).

    Raises
    ------
    InputError
        ``name`` = ``"rate"`` (not a finite number > 0 Hz), ``"duration"`` (not a finite number
        of at least one control period 1/rate s) or ``"substeps"`` (not an integer >= 1).
    """
    if not (isinstance(rate, (int, float)) and np.isfinite(rate) and rate > 0):
        raise InputError("rate", rate, "a finite number > 0 Hz")
    dt = 1.0 / float(rate)
    if not (isinstance(duration, (int, float)) and np.isfinite(duration) and duration >= dt):
        raise InputError("duration", duration, f"a finite number >= one control period 1/rate = {dt} s")
    if not (isinstance(substeps, (int, np.integer)) and substeps >= 1):
        raise InputError("substeps", substeps, "an integer >= 1")
    return dt, int(round(duration / dt))


def holding_torques(system, q, v, wrenches) -> list[np.ndarray]:
    """``Gamma_i(q, v) - J_i^T h_i^d``: torques under which every EE feels its wrench h_i^d
    (``wrenches[i]``, shape (6,), N and N m, world axes at the EE origin), N m."""
    return [arm.nonlinear_effects(qi, vi) - arm.jacobian(qi).T @ h
            for arm, qi, vi, h in zip(system.arms, q, v, wrenches)]


def run_closed_loop(system, coordinator, controllers, duration: float, rate: float = 1000.0, substeps: int = 1,
                    sensor: ForceTorqueSensor | None = None, simulator: Plant | None = None, q0=None,
                    record_every: int = 1, progress: bool | None = None, observer=None,
                    wrench_filter=None) -> LoopResult:
    """Run the cooperative closed loop for ``duration`` s at ``rate`` Hz from rest at ``q0``.

    Parameters
    ----------
    system : CooperativeSystem
        The plant (true arms, object and grasps).
    coordinator : ObjectCoordinator
        Sends each arm its setpoint; started here with the arms' initial EE poses.
    controllers : list of callables ``(ArmMeasurement, ArmSetpoint) -> tau``
        One per arm, each with ``reset(q0, v0)``.
    substeps : int
        Simulator steps per control period (torques held constant).
    sensor : ForceTorqueSensor, optional
        F/T noise and bias; ideal if None.
    simulator : Plant, optional
        Plant integrator; ``Simulator(system)`` (Gauss, RK4, projection) if None.
    q0 : list of ndarray, optional
        Initial joints (closed chain); ``system.q0`` if None. Velocities start at zero.
    record_every : int
        Record every this many control instants (and the last one).
    progress : bool or None
        Draw a progress bar on stderr (:func:`coop_pin.model.progress.progress_bar`; None: on a
        terminal only).
    observer : callable ``(list of ArmMeasurement) -> None``, optional
        Called at every control instant with all arms' measurements, before the coordinator
        computes that instant's setpoints: the hook through which a higher layer (e.g. an
        online grasp estimator, :mod:`coop_pin.experiments.adaptive_cooperation`) updates the
        coordinator.
    wrench_filter : callable ``(list of ArmMeasurement, tau) -> list of ArmMeasurement``, optional
        Applied to the measurements every period before the observer and the controllers see
        them, with ``tau`` the torques held over the period just ended (the holding torques at
        t = 0), e.g. :class:`coop_pin.control.wrench_filter.ObjectWrenchFilter`; the run records
        the raw readings.

    The arms may have different joint counts: the recorded q, v and torques are zero-padded
    to the largest (:func:`coop_pin.sim.trajectory.pad_arms`).

    Raises
    ------
    InputError
        Before any simulation: bad timing settings (:func:`check_loop_settings`), ``name`` =
        ``"controllers"`` (not one per arm), ``"record_every"`` (not an integer >= 1), or a bad
        sensor (:meth:`ForceTorqueSensor.checked`).
    DriftError
        When an arm's commanded torque stops being finite (the loop diverged): ``t`` and ``arm`` say
        when and which.
    """
    dt, steps = check_loop_settings(rate, duration, substeps)
    if len(controllers) != system.N:
        raise InputError("controllers", len(controllers), f"one controller per arm, N = {system.N}")
    if not (isinstance(record_every, (int, np.integer)) and record_every >= 1):
        raise InputError("record_every", record_every, "an integer >= 1")
    sensor = (sensor or ForceTorqueSensor()).checked(system.N)
    rng = np.random.default_rng(sensor.seed) if np.any(sensor.noise_std) else None
    bias = sensor.bias if np.any(sensor.bias) else None
    sim = Simulator(system) if simulator is None else simulator
    q = [np.array(x, dtype=float) for x in (system.q0 if q0 is None else q0)]
    v = [np.zeros(arm.nv) for arm in system.arms]
    coordinator.start([arm.ee_pose(qi) for arm, qi in zip(system.arms, q)])
    for c, qi, vi in zip(controllers, q, v):
        c.reset(qi, vi)
    tau = holding_torques(system, q, v, [sp.wrench for sp in coordinator(0.0)])
    wrench = sim.dynamics(q, v, tau).wrenches
    rec, t_start = _Recorder(system), time.perf_counter()
    bar, every = progress_bar(steps * dt, "simulate", "s", progress, bar_format=_BAR), max(1, steps // 100)
    for k in range(steps + 1):
        t = k * dt
        h_meas = wrench if bias is None else wrench + bias
        if rng is not None:
            h_meas = h_meas + sensor.noise_std * rng.standard_normal(wrench.shape)
        meas = [ArmMeasurement(t, qi, vi, hi) for qi, vi, hi in zip(q, v, h_meas)]
        if wrench_filter is not None:
            meas = wrench_filter(meas, tau)
        if observer is not None:
            observer(meas)
        setpoints = coordinator(t)
        tau = [c(m, sp) for c, m, sp in zip(controllers, meas, setpoints)]
        _check_diverged(t, tau)
        if k < steps:
            q_next, v_next, now, last = _advance(sim, q, v, tau, dt, substeps)
            wrench = last.wrenches
        else:
            q_next, v_next, now = q, v, sim.dynamics(q, v, tau)
        if k % record_every == 0 or k == steps:
            rec.add(t, q, v, now, coordinator.task(t).pose, tau, h_meas, setpoints)
        q, v = q_next, v_next
        if k % every == 0 or k == steps:
            bar.update(t - bar.n)
    bar.close()
    wall = time.perf_counter() - t_start
    meta = {**scenario_meta(system), "rate": float(rate), "substeps": int(substeps), "duration": steps * dt,
            "method": sim.method, "integrator": sim.integrator,
            "baumgarte": None if sim.baumgarte is None else list(sim.baumgarte), "project": sim.project,
            "check_regular": sim.check_regular, "wall_time": wall}
    return rec.result(meta, wall)


_BAR = "{l_bar}{bar}| {n:.2f}/{total:.2f} s simulated [{elapsed}<{remaining}]"


def _check_diverged(t: float, tau) -> None:
    """:class:`DriftError` (with ``t`` and ``arm``) when an arm's commanded torque is not finite.

    The sum of squares of finite torques is finite unless it overflows, so ``tau_i . tau_i``
    (one BLAS call, no Python-level reduction wrapper) screens each arm per period and only a
    non-finite one is checked entry by entry."""
    for i, tau_i in enumerate(tau):
        if not math.isfinite(tau_i.dot(tau_i)) and not np.isfinite(tau_i).all():
            raise DriftError(t, np.inf, np.inf, what=f"the closed loop diverged: arm {i}'s torque", arm=i)


def _advance(sim, q, v, tau, dt, substeps):
    """Hold ``tau`` for one control period; return the new state and the first and last
    stage dynamics (the first is at ``(q, v, tau)``, the last feeds the F/T sensor)."""
    h = dt / substeps
    q, v, first = sim.step(q, v, tau, h)
    last = first
    for _ in range(substeps - 1):
        q, v, last = sim.step(q, v, tau, h)
    return q, v, first, last


class _Recorder:
    """Collects one row per recorded control instant and assembles a :class:`LoopResult`."""

    def __init__(self, system):
        self.system, self.rows = system, []

    def add(self, t, q, v, cd, wMo_des, tau, h_meas, setpoints) -> None:
        system = self.system
        pose_res, vel_res = grasp_residuals(system, q, v)
        self.rows.append({
            "t": t, "q": pad_arms(q), "v": pad_arms(v), "object_pose": pin.SE3ToXYZQUAT(system.object_pose(q)),
            "object_twist": system.object_twist(q, v), "wrenches": cd.wrenches, "residual": pose_res,
            "velocity_residual": vel_res, "object_wrench": cd.object_wrench,
            "object_pose_desired": pin.SE3ToXYZQUAT(wMo_des), "tau": pad_arms(tau),
            "measured_wrenches": np.array(h_meas), "desired_wrenches": np.array([sp.wrench for sp in setpoints]),
        })

    def result(self, meta: dict, wall: float) -> LoopResult:
        col = {k: np.array([r[k] for r in self.rows]) for k in self.rows[0]}
        traj = Trajectory(meta=meta, **{k: col[k] for k in Trajectory.ARRAYS})
        return LoopResult(traj, col["object_pose_desired"], col["tau"], col["measured_wrenches"],
                          col["desired_wrenches"], wall)
