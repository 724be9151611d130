"""Online adaptive cooperation in SE(3): the self-tuning scheme of Fig. 4.4 closed in the loop.

Beyond the thesis, which proves adaptive cooperation in SE(2) only (Theorem 9) and leaves
SE(3) as future work. Every control period (the 1 kHz loop of
:func:`coop_pin.control.loop.run_closed_loop`):

1. each arm's local EE twist from its own encoders (:func:`~coop_pin.estimation.cascaded.ee_local_twists`);
2. one step of :class:`~coop_pin.estimation.recursive.RecursiveGraspEstimator` (relative grasps
   of the followers in the leader's EE frame, gated by the online PE monitor (A.12));
3. optionally (``closure_time_constant``), the estimates pulled toward the relative EE poses the
   encoders give, ``wMee_1^-1 wMee_j`` (the closure, :meth:`RecursiveGraspEstimator.correct`;
   docs/estimation.md, "The closure against the twists");
4. when the estimator updated, the coordinator (``anchor=False``) is given the object-frame grasps
   ``oMee_1 1M_j_hat``: grasp matrix, load distribution (4.13) and setpoint poses are rebuilt.

The start: the coordinator blends its setpoints from the arms' measured initial EE poses to the
estimate-based ones over ``blend`` seconds (``ObjectCoordinator(blend=...)``), and the estimator
(its PE window included) starts when the blend ends, so the start transient itself, which moves
the object about axes the task does not, is neither a jolt nor data.

The leader's grasp ``oMee_1`` defines the object frame and is taken as known: relative motion
cannot identify it. Without ``adapt`` the same estimator runs as a monitor only and the
coordinator keeps the biased grasps: the non-adaptive loop of the comparison.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from coop_pin.control.coordination import ObjectCoordinator
from coop_pin.control.loop import LoopResult
from coop_pin.control.task_run import LoopSettings, kernel_wrenches, pose_errors, run_task
from coop_pin.control.wrench_filter import ObjectWrenchFilter
from coop_pin.estimation.cascaded import ee_local_twists
from coop_pin.estimation.recursive import RecursiveGraspEstimator
from coop_pin.model import checks as check


def biased_grasps(grasps, rotation_bias, displacement_bias) -> list[pin.SE3]:
    """Followers' grasps ``oMee_j`` (j = 2..N) perturbed in the object frame, the leader's kept.

    ``oR_j_hat = exp(S(rotation_bias_j)) oR_j`` and ``^o r_j_hat = ^o r_j + displacement_bias_j``.

    Parameters
    ----------
    grasps : list of N pinocchio.SE3
    rotation_bias : ndarray, shape (N-1, 3)
        Rotation vectors, object axes, rad.
    displacement_bias : ndarray, shape (N-1, 3)
        Object axes, m.
    """
    dth = check.array("rotation_bias", rotation_bias, (len(grasps) - 1, 3))
    dr = check.array("displacement_bias", displacement_bias, (len(grasps) - 1, 3))
    out = [pin.SE3(grasps[0])]
    for M, a, d in zip(grasps[1:], dth, dr):
        out.append(pin.SE3(pin.exp3(a) @ M.rotation, M.translation + d))
    return out


#: seconds of the start blend of :func:`run_adaptive` (docs/estimation.md, "The start")
START_BLEND = 1.0

#: unit directions (object axes) of the follower biases of :func:`follower_bias`, cycled
BIAS_DIRECTIONS = (np.array([[0.0, 0.6, 0.8], [0.8, -0.6, 0.0], [0.6, 0.0, -0.8]]),
                   np.array([[0.0, 0.6, 0.8], [0.8, 0.0, -0.6], [-0.6, 0.8, 0.0]]))


def follower_bias(n_followers: int, rotation: float, displacement: float) -> tuple[np.ndarray, np.ndarray]:
    """Rotation vectors (rad) and displacements (m), each (n_followers, 3), of norms ``rotation``
    and ``displacement`` along :data:`BIAS_DIRECTIONS` (the biases of the study and the CLI)."""
    rot, disp = (np.resize(d, (n_followers, 3)) for d in BIAS_DIRECTIONS)
    return float(rotation) * rot, float(displacement) * disp


class GraspAdaptation:
    """Observer of the closed loop: estimator step, then (if ``adapt``) new coordinator grasps.

    Records per period ``t`` (T,), ``R`` (T, N-1, 3, 3), ``r`` (T, N-1, 3), ``excited`` (T,),
    ``lambda_min`` (T,) (the monitor's Gram eigenvalue, rad^2/s). The estimator is fed from
    ``start`` (s) on; before, the records hold its initial state (no update, Gram empty).
    ``closure_gain`` (0 < gain <= 1, None: off): after every estimator step, the fraction of the way
    the estimates move toward the measured relative EE poses (:meth:`RecursiveGraspEstimator.correct`).
    """

    def __init__(self, system, coordinator: ObjectCoordinator, estimator: RecursiveGraspEstimator,
                 adapt: bool = True, start: float = 0.0, closure_gain: float | None = None):
        self.system, self.coordinator, self.estimator, self.adapt = system, coordinator, estimator, bool(adapt)
        self.leader = pin.SE3(coordinator.o_R[0], coordinator.o_r[0])      # oMee_1, defines {o}
        self.start = float(start) - 0.5 * estimator.dt                     # first period at t >= start
        self.closure_gain = closure_gain
        self.rows = []

    def __call__(self, measurements) -> None:
        m0 = measurements[0]
        state = self.estimator.monitor
        if m0.t >= self.start:
            q = [m.q for m in measurements]
            state = self.estimator.update(m0.t, ee_local_twists(self.system, q, [m.v for m in measurements]))
            if self.closure_gain is not None:
                ee = [arm.ee_pose(qi) for arm, qi in zip(self.system.arms, q)]
                self.estimator.correct([ee[0].inverse() * M for M in ee[1:]], self.closure_gain)
        if self.adapt and state.excited:
            self.coordinator.set_grasps(self.estimator.object_grasps(self.leader))
        self.rows.append((m0.t, self.estimator.R.copy(), self.estimator.r.copy(), state.excited, state.lambda_min))

    def history(self) -> dict:
        """The records as arrays (keys ``t``, ``R``, ``r``, ``excited``, ``lambda_min``)."""
        return {k: np.array(col) for k, col in zip(("t", "R", "r", "excited", "lambda_min"), zip(*self.rows))}


@dataclass(frozen=True)
class AdaptiveRun:
    """One closed-loop run with grasp estimates, and its measures over time (one row per period).

    Attributes
    ----------
    loop : LoopResult
    t : ndarray, shape (T,)
        s.
    rotation_error, displacement_error : ndarray, shape (T, N-1)
        ``|log(1R_j_hat^T 1R_j)|`` (rad) and ``|^1 r_1j_hat - ^1 r_1j|`` (m) of the estimator.
    internal_force, internal_torque : ndarray, shape (T,)
        Largest per-EE norm of the Ker(G) part of the true EE wrenches (3.10), N and N m.
    position_error, orientation_error : ndarray, shape (T,)
        Object pose error against the task, m and rad.
    excited : ndarray of bool, shape (T,)
        The PE monitor's verdict (updates happened exactly there).
    """

    loop: LoopResult
    t: np.ndarray
    rotation_error: np.ndarray
    displacement_error: np.ndarray
    internal_force: np.ndarray
    internal_torque: np.ndarray
    position_error: np.ndarray
    orientation_error: np.ndarray
    excited: np.ndarray


def run_adaptive(system, task, duration: float, rotation_bias, displacement_bias, adapt: bool = True,
                 settings: LoopSettings | None = None, sensor=None, estimator_options: dict | None = None,
                 record_every: int = 1, progress=None, blend: float = START_BLEND,
                 wrench_filter: dict | None = None, plant=None,
                 closure_time_constant: float | None = None) -> AdaptiveRun:
    """Run ``task`` with the followers' grasps biased, adapting them online if ``adapt``.

    The coordinator blends from the measured initial EE poses to the biased-grasp setpoints over
    ``blend`` s (0: a step at t = 0) and the estimator starts at ``t = blend``, from the biased
    relative grasps, adaptive or not (the same start for both); ``estimator_options`` go to
    :class:`RecursiveGraspEstimator` (forgetting, window, min_excitation, p0_*); ``record_every``
    and ``progress`` to :func:`~coop_pin.control.task_run.run_task`. ``wrench_filter``: the time
    constants (keyword arguments, s; ``{}`` for the defaults) of an
    :class:`~coop_pin.control.wrench_filter.ObjectWrenchFilter` on the coordinator's object model and
    estimates between the F/T sensors and the controllers (None: the raw readings); ``plant``:
    another plant than the Simulator of ``settings`` (:func:`~coop_pin.control.task_run.run_task`);
    ``closure_time_constant`` (s, None: off): the estimates pulled toward the measured closure with
    gain ``1 - exp(-dt / T)`` per period (:class:`GraspAdaptation`). Bad input raises
    :class:`~coop_pin.model.errors.InputError` before any simulation.
    """
    settings = LoopSettings() if settings is None else settings
    dt = 1.0 / settings.rate
    gain = None if closure_time_constant is None else \
        1.0 - np.exp(-dt / check.positive_number("closure_time_constant", closure_time_constant, "s"))
    hat = biased_grasps(system.grasps, rotation_bias, displacement_bias)
    coordinator = ObjectCoordinator.from_system(system, task, grasps=hat, anchor=False, blend=blend)
    rel = [hat[0].inverse() * M for M in hat[1:]]
    estimator = RecursiveGraspEstimator(np.array([M.rotation for M in rel]), np.array([M.translation for M in rel]),
                                        dt, **(estimator_options or {}))
    observer = GraspAdaptation(system, coordinator, estimator, adapt, start=coordinator.blend, closure_gain=gain)
    filt = None if wrench_filter is None else ObjectWrenchFilter([arm.derived() for arm in system.arms], coordinator,
                                                                 dt, **wrench_filter)
    loop = run_task(system, task, duration, settings, coordinator=coordinator, sensor=sensor, observer=observer,
                    record_every=record_every, progress=progress, wrench_filter=filt, plant=plant)
    hist = observer.history()
    k = np.searchsorted(hist["t"], loop.trajectory.t)                 # the recorded instants
    return _measures(system, loop, {key: x[k] for key, x in hist.items()})


def _measures(system, loop: LoopResult, hist: dict) -> AdaptiveRun:
    """Estimation errors against the true relative grasps, internal wrench and pose errors."""
    true = [system.grasps[0].inverse() * M for M in system.grasps[1:]]
    rot = np.array([[np.linalg.norm(pin.log3(R.T @ M.rotation)) for R, M in zip(Rk, true)] for Rk in hist["R"]])
    disp = np.linalg.norm(hist["r"] - np.array([M.translation for M in true]), axis=2)
    h_int = kernel_wrenches(system, loop)
    dp, da = pose_errors(loop)
    return AdaptiveRun(loop, hist["t"], rot, disp, np.linalg.norm(h_int[:, :, :3], axis=2).max(1),
                       np.linalg.norm(h_int[:, :, 3:], axis=2).max(1), dp, da, hist["excited"])


def settling_time(t, x, tol: float) -> float:
    """First time after which ``x`` (T,) or (T, k) stays below ``tol``; NaN if it never does."""
    bad = np.asarray(x).reshape(len(t), -1).max(axis=1) >= tol
    if not bad.any():
        return float(t[0])
    last = int(np.flatnonzero(bad)[-1])
    return float(t[last + 1]) if last + 1 < len(t) else float("nan")
