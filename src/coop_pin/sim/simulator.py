"""Time integration of the closed chain with constraint stabilization and a drift monitor.

The state is ``(q, v)`` of all arms; the object follows from arm 1 and its grasp. Each step
evaluates :func:`coop_pin.dynamics.constrained_dynamics` (any method) with the torques held
constant over the step, integrates (RK4, semi-implicit Euler or scipy's ``solve_ivp``, all from
:mod:`coop_pin.sim.integrators`) and then optionally projects back onto the constraint manifold:
positions of arms 2..N by the damped least-squares IK of :mod:`coop_pin.model.ik` onto
``wMo oMee_i`` (wMo from arm 1), velocities by
:meth:`CooperativeSystem.project_velocity`. Baumgarte terms (``e_dd + alpha e_dot + beta e =
0``) can be added to the acceleration constraint. The grasp residual is recorded every step.
An external (disturbance) wrench ``h_tilde_o`` on the object (2.25) can be given as a
constant or as a function of time; like the torques it is held over each step.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from coop_pin import kernels
from coop_pin.dynamics import (
    METHODS,
    ConstrainedDynamics,
    check_baumgarte,
    check_object_wrench,
    compiled,
    constrained_dynamics,
    stacked_dynamics,
    stacked_inputs,
)
from coop_pin.model import checks as check
from coop_pin.model.errors import DriftError, InputError
from coop_pin.model.grasp import grasp_twists
from coop_pin.model.progress import progress_bar
from coop_pin.sim.integrators import (
    check_dt,
    rk4_step_second_order,
    semi_implicit_euler_step,
    solve_ivp_step,
    time_grid,
)
from coop_pin.sim.trajectory import Trajectory, pad_arms, scenario_meta

INTEGRATORS = ("rk4", "euler", "solve_ivp")
PROJECT_MAX_ITER = 10      # IK steps per arm of the position projection
WRENCH_SOURCES = "None, a (6,) array [f; t] (N, N m) or a callable t -> (6,)"


class Simulator:
    """Fixed-step integrator of a :class:`~coop_pin.model.system.CooperativeSystem`.

    Parameters
    ----------
    system : CooperativeSystem
    method : {"gauss", "kkt", "pinocchio"}
        Constrained-dynamics formulation used at every stage.
    integrator : {"rk4", "euler", "solve_ivp"}
        From :mod:`coop_pin.sim.integrators`: classical RK4 on ``(q, v)``
        (:func:`~coop_pin.sim.integrators.rk4_step_second_order`, four dynamics calls a step),
        semi-implicit (symplectic) Euler ``v+ = v + dt a(q, v)``, ``q+ = q + dt v+`` (one call),
        or scipy's adaptive ``solve_ivp`` (RK45, ``rtol``/``atol``) over each step.
    baumgarte : (alpha, beta) or None
        Baumgarte gains in 1/s and 1/s^2 (e.g. ``(2/dt_c, 1/dt_c^2)`` for a time constant dt_c).
    project : bool
        Project positions and velocities onto the constraint manifold after every step.
    project_tol : float
        The position projection stops when every closure residual ``||e_i||_2`` is at most
        this (m and rad mixed).
    rtol, atol : float
        Tolerances for ``integrator="solve_ivp"``.
    check_regular : bool
        Passed to :func:`~coop_pin.dynamics.constrained_dynamics` at every stage: raise
        :class:`~coop_pin.model.arm.SingularPoseError` at singular arm poses (default, safe).
        ``"kkt"`` and ``"pinocchio"`` can run through them with ``False``; ``"gauss"`` cannot
        (it then fails inside the solve instead of with a clear error). Cost per dynamics call
        (README "Timings"): small for gauss, which decides by a trace bound on the M^Lambda_i
        it computes anyway; for kkt and pinocchio one batched Cholesky of ``J_i J_i^T``
        (pinocchio also needs the Jacobians from an extra ``computeJointJacobians``).
    object_wrench : None, array_like (6,) or callable ``t -> (6,)``
        External wrench ``h_tilde_o`` on the object, ``[f; t]`` at its COM, world axes (N, N m),
        (2.25). A callable is evaluated at the simulator clock :attr:`t` at the start of each
        step and held over the step.

    Attributes
    ----------
    t : float
        Simulator clock, s: 0 at construction, advanced by ``dt`` by every :meth:`step`.

    Raises
    ------
    InputError
        ``name="method"``, ``"integrator"`` or ``"object_wrench"`` for a value not accepted.
    """

    def __init__(self, system, method="gauss", integrator="rk4", baumgarte=None, project=True,
                 project_tol=1e-13, rtol=1e-10, atol=1e-12, check_regular=True, object_wrench=None):
        check.one_of("method", method, METHODS)
        check.one_of("integrator", integrator, INTEGRATORS)
        self.system, self.method, self.integrator = system, method, integrator
        self.baumgarte, self.project, self.project_tol = check_baumgarte(baumgarte), bool(project), float(project_tol)
        self.rtol, self.atol, self.check_regular = rtol, atol, bool(check_regular)
        if not (object_wrench is None or callable(object_wrench)):
            object_wrench = _constant_wrench(object_wrench)
        self.object_wrench, self.t = object_wrench, 0.0
        self._step_settings = None              # (options, the kernel's converted options) of the last step
        self._nv = [a.nv for a in system.arms]
        ends = np.cumsum(self._nv)
        self._slices = [slice(int(a), int(b)) for a, b in zip(np.r_[0, ends[:-1]], ends)]

    def wrench_at(self, t: float):
        """The object wrench ``h_tilde_o`` applied at time ``t`` ((6,) array or None)."""
        return self.object_wrench(t) if callable(self.object_wrench) else self.object_wrench

    def dynamics(self, q, v, tau, object_wrench=None) -> ConstrainedDynamics:
        """Constrained dynamics at ``(q, v, tau)`` with this simulator's method and gains; the
        object wrench is ``object_wrench`` if given, else :meth:`wrench_at` the clock."""
        w = self.wrench_at(self.t) if object_wrench is None else object_wrench
        return constrained_dynamics(self.system, q, v, tau, method=self.method, baumgarte=self.baumgarte,
                                    check_regular=self.check_regular, object_wrench=w)

    def step(self, q, v, tau, dt: float):
        """Advance the state by ``dt`` with ``tau`` and the object wrench held constant; the clock
        :attr:`t` advances by ``dt``.

        Returns
        -------
        q_next, v_next : list of ndarray
        dynamics : ConstrainedDynamics
            Evaluated at the start state ``(q, v)``: the first stage, reused by the integrator.

        Raises
        ------
        InputError
            ``name="dt"`` unless ``dt`` is a finite number > 0 s; bad ``q``, ``v``, ``tau`` as
            :func:`~coop_pin.dynamics.constrained_dynamics` raises them, before any work.
        """
        dt = check_dt(dt)
        w = self.wrench_at(self.t)
        if callable(self.object_wrench):
            w = check_object_wrench(w)
        out = self._compiled_step(q, v, tau, w, dt, per_arm=True)           # float64 arrays: the kernel reads them
        if out is None:
            out = self._checked_step(*stacked_inputs(self.system, q, v, tau, self._nv), w, dt)  # the input check
        self.t += dt
        return out

    def _checked_step(self, x_q, x_v, T, w, dt):
        """:meth:`step` from stacked, checked inputs: in the kernel where it applies, else in Python."""
        out = self._compiled_step(x_q, x_v, T, w, dt, per_arm=False)
        if out is not None:
            return out
        first = self._solve(x_q, x_v, T, w)
        x_q, x_v = self._advance(x_q, x_v, T, w, dt, np.concatenate(first.ddq))
        q_next, v_next = [x_q[s] for s in self._slices], [x_v[s] for s in self._slices]
        if self.project:
            q_next = project_position(self.system, q_next, self.project_tol)
            v_next = self.system.project_velocity(q_next, v_next)
        return q_next, v_next, first

    def _compiled_step(self, q, v, tau, w, dt, per_arm: bool):
        """The whole step in the compiled kernel (:func:`coop_pin.dynamics.compiled.compiled_step`)
        for Gauss with RK4 or semi-implicit Euler; None where it does not apply, where the kernel
        does not read the inputs (``per_arm``) or where it hands the step back (near a singular
        pose; the kernel is then tried once more before the Python path runs)."""
        if not (kernels.compiled("step") and self.method == "gauss" and self.integrator in ("rk4", "euler")):
            return None
        key = (self.integrator, self.project, self.project_tol, self.baumgarte)
        if self._step_settings is None or self._step_settings[0] != key:      # options changed since the last step
            self._step_settings = key, compiled.step_settings(self.integrator == "rk4", self.project,
                                                              self.project_tol, PROJECT_MAX_ITER, self.baumgarte)
        return compiled.compiled_step(self.system, q, v, tau, dt, self._step_settings[1], w, self.check_regular,
                                      per_arm)

    def _solve(self, x_q, x_v, T, w) -> ConstrainedDynamics:
        """Dynamics at stacked, already checked inputs (no per-stage validation)."""
        return stacked_dynamics(self.system, x_q, x_v, T, self.method, self.baumgarte, self.check_regular, w)

    def _advance(self, x_q, x_v, T, w, dt, a1):
        """Stacked ``(q, v)`` after ``dt`` with ``T`` and ``w`` held; ``a1`` is the first stage's ddq."""
        def accel(xq, xv):
            return np.concatenate(self._solve(xq, xv, T, w).ddq)

        if self.integrator == "rk4":
            return rk4_step_second_order(accel, x_q, x_v, dt, a1)
        if self.integrator == "euler":
            return semi_implicit_euler_step(accel, x_q, x_v, dt, a1)
        n = len(x_q)
        x = solve_ivp_step(lambda _t, x: np.concatenate([x[n:], accel(x[:n], x[n:])]), 0.0,
                           np.concatenate([x_q, x_v]), dt, "RK45", self.rtol, self.atol)
        return x[:n], x[n:]


def project_position(system, q, tol=1e-13, max_iter=PROJECT_MAX_ITER):
    """Move arms 2..N onto their grasps of the object placed by arm 1; arm 1 is kept.

    Each arm i >= 2 runs the one IK (:meth:`Arm.inverse_kinematics`, damped least squares on
    the closure error of :mod:`coop_pin.model.ik`) from its current ``q_i`` onto
    ``wMo oMee_i``, without restarts or joint-limit clipping (a simulated state need not
    respect the limits), until its closure residual is ``<= tol`` (m and rad mixed) or
    ``max_iter`` steps.

    Returns
    -------
    list of ndarray
        New joint positions (arm 1 unchanged).
    """
    wMo = system.object_pose(q)
    out = [np.asarray(q[0], float)]
    for arm, qi, g in zip(system.arms[1:], q[1:], system.grasps[1:]):
        out.append(arm.inverse_kinematics(wMo * g, qi, tol, max_iter, restarts=0, within_limits=False).q)
    return out


def grasp_residuals(system, q, v):
    """Pose and velocity closure residuals, max over arms.

    The pose residual is the largest closure residual ``||e_i||_2`` (m and rad mixed,
    :meth:`ClosedChain.closure_residual`); the velocity residual the largest entry of
    ``|J_i v_i - G_i^T x_dot_o|`` (m/s and rad/s), x_dot_o the object twist from arm 1.
    """
    pose = float(system.closure_residual(q).max())
    r = system.grasp_vectors(system.object_pose(q))
    twists = np.array([arm.jacobian(qi) @ vi for arm, qi, vi in zip(system.arms, q, v)])
    vel = float(np.abs(twists - grasp_twists(r, system.object_twist(q, v))).max())
    return pose, vel


def simulate(system, q0, v0, tau_fn, duration: float, dt: float, max_residual: float | None = None,
             object_wrench=None, progress: bool | None = None, **simulator_kwargs) -> Trajectory:
    """Integrate the closed chain from ``(q0, v0)`` for ``duration`` s with step ``dt``.

    Parameters
    ----------
    system : CooperativeSystem
    q0, v0 : list of ndarray, shape (nv_i,)
    tau_fn : callable ``tau_fn(t, q, v) -> list of ndarray``
        Joint torques, held constant over each step.
    duration, dt : float
        s. The trajectory has ``round(duration / dt) + 1`` samples.
    max_residual : float, optional
        Drift monitor: raise :class:`DriftError` when the grasp residual exceeds it.
    object_wrench : None, array_like (6,) or callable ``t -> (6,)``
        External wrench on the object (see :class:`Simulator`), held over each step.
    progress : bool or None
        A progress bar over the steps on stderr (None: on a terminal only).
    **simulator_kwargs
        Passed to :class:`Simulator` (method, integrator, baumgarte, project, ...).

    Raises
    ------
    InputError
        ``name="dt"`` / ``"duration"`` unless ``0 < dt <= duration`` (finite); bad Simulator
        settings as :class:`Simulator` raises them.
    DriftError
        When ``max_residual`` is exceeded.
    """
    dt = check_dt(dt)
    times = time_grid(duration, dt)
    steps = len(times) - 1
    sim = Simulator(system, object_wrench=object_wrench, **simulator_kwargs)
    q, v = [np.array(x, float) for x in q0], [np.array(x, float) for x in v0]
    rows = []
    with progress_bar(steps, "simulate", "step", progress) as bar:
        for k, t in enumerate(times):
            tau = tau_fn(t, q, v)
            if k < steps:
                q_next, v_next, cd = sim.step(q, v, tau, dt)
            else:
                cd = sim.dynamics(q, v, tau)
            rows.append(_sample(system, t, q, v, cd, max_residual))
            if k < steps:
                q, v = q_next, v_next
                bar.update()
    meta = {**scenario_meta(system), "method": sim.method, "integrator": sim.integrator, "dt": dt,
            "baumgarte": None if sim.baumgarte is None else list(sim.baumgarte), "project": sim.project,
            "object_wrench": _describe_wrench(object_wrench),
            "max_residual": float(max(r["residual"] for r in rows))}
    return _assemble(rows, meta)


def _sample(system, t, q, v, cd, max_residual) -> dict:
    pose_res, vel_res = grasp_residuals(system, q, v)
    if max_residual is not None and pose_res > max_residual:
        raise DriftError(t, pose_res, max_residual)
    return {"t": t, "q": pad_arms(q), "v": pad_arms(v), "object_pose": pin.SE3ToXYZQUAT(system.object_pose(q)),
            "object_twist": system.object_twist(q, v), "wrenches": cd.wrenches, "residual": pose_res,
            "velocity_residual": vel_res, "object_wrench": cd.object_wrench}


def _assemble(rows, meta) -> Trajectory:
    return Trajectory(meta=meta, **{k: np.array([r[k] for r in rows]) for k in Trajectory.ARRAYS})


def _constant_wrench(value) -> np.ndarray:
    """A constant object wrench, checked by :func:`check_object_wrench` (the error names callables too)."""
    try:
        return check_object_wrench(value)
    except ValueError:
        raise InputError("object_wrench", value, WRENCH_SOURCES) from None


def _describe_wrench(value):
    """JSON-able note of the object wrench: None, the constant, or "callable"."""
    if value is None or callable(value):
        return None if value is None else "callable"
    return [float(x) for x in np.asarray(value, float)]

