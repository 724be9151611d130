"""The optimal-control problem of an object task and its solve by Crocoddyl's box-FDDP.

:func:`plan_task` builds one :class:`~coop_pin.optimal.action_model.ClosedChainActionModel`
per knot (integrated over the knot spacing ``dt`` by :data:`INTEGRATORS`), tracking the task's
object pose and twist, with the terminal object pose at rest, starting from the scenario's
closed, standing chain, warm-started with the static torques of the thesis' internal-free load
distribution where they are within the torque limits
(:func:`~coop_pin.optimal.standing.standing_torques`), and solves it with
``crocoddyl.SolverBoxFDDP`` (the URDF torque limits as control bounds) to Crocoddyl's default
stopping criterion.
"""

from __future__ import annotations

import time
from dataclasses import asdict, dataclass, replace

import crocoddyl
import numpy as np

from coop_pin.model import checks as check
from coop_pin.model.errors import InputError
from coop_pin.model.progress import progress_bar
from coop_pin.model.robots import UNBOUNDED
from coop_pin.optimal import costs as C
from coop_pin.optimal.action_model import ClosedChainActionModel
from coop_pin.optimal.knot import Knot, arm_columns
from coop_pin.optimal.standing import standing_torques
from coop_pin.optimal.weights import CostWeights

#: closure stabilization of the planner's dynamics, (alpha, beta) in 1/s, 1/s^2
BAUMGARTE = (20.0, 100.0)
#: fraction of each joint's position range kept clear of the URDF limits
POSITION_MARGIN = 0.02
#: fraction of each joint's velocity limit kept clear (the barrier's softness left a bound by up
#: to 0.004 rad/s on the three-arm plate's half lift at a barrier weight of 1e3, within 2 % of a
#: Panda's 2.175 rad/s; docs/planner.md gives the excess at the default weight)
VELOCITY_MARGIN = 0.02
#: the velocity limit the joint-limit barrier measures velocities against, rad/s: a Panda shoulder's
#: (:func:`state_box_weights`)
REFERENCE_VELOCITY = 2.175
#: the largest weight of a velocity in the joint-limit barrier, against a Panda shoulder's 1
#: (:func:`state_box_weights`)
VELOCITY_WEIGHT_CAP = 30.0
#: the effort limit a joint without one (robots.UNBOUNDED) is weighed by in the torque term, N m:
#: a Panda shoulder's, the joint the default torque weight is chosen for (weights.CostWeights)
REFERENCE_EFFORT = 87.0
#: smallest singular value of each arm's Jacobian the plan keeps (the tasks' reachability check asks 0.02)
SIGMA_MARGIN = 0.05
#: box-FDDP's initial regularization of the backward pass when a solve is repeated with damped
#: first steps (:func:`plan_task`; Crocoddyl's default is 1e-9)
DAMPED_REGULARIZATION = 0.1
#: the integrators of a knot interval, ``dt`` s, of a differential action model: Crocoddyl's
#: (semi-implicit) Euler step, one evaluation a knot; its classical fourth-order Runge-Kutta, four.
#: Euler's knots leave the closure by O(dt) (7.6 mm at 20 ms on a 0.5 s dual-Panda lift, where the
#: Baumgarte term then shifts the wrenches the costs see from the plant's), RK4's by O(dt^4)
INTEGRATORS = {
    "euler": lambda dam, dt: crocoddyl.IntegratedActionModelEuler(dam, dt),
    "rk4": lambda dam, dt: crocoddyl.IntegratedActionModelRK(dam, crocoddyl.RKType.four, dt),
}


@dataclass
class SolveReport:
    """What the solver did.

    Attributes
    ----------
    converged : bool          Crocoddyl's stopping criterion met (``stop < th_stop``) and the plan feasible
    iterations : int
    cost : float
    stop : float              the stopping criterion's value at the end
    tolerance : float         the criterion's threshold (Crocoddyl's default ``th_stop``)
    feasible : bool           no dynamic gaps left
    feasibility : float       the dynamic gaps' norm at the end
    solve_time : float        wall time of the solve, s
    time_per_iteration : float  s
    derivatives : str         the dynamics' derivatives the solve used: ``"exact"``
                              (:mod:`coop_pin.optimal.derivatives`); plan files of earlier versions may say
                              ``"finite differences"``
    limit_excess : float      how far the plan leaves the URDF's position (rad), velocity (rad/s) or
                              torque (N m) limits at worst, 0 within them (the position and velocity
                              limits are barriers of the cost, so a plan can leave them)
    box_excess : float        how far a grasp's wrench in its EE frame leaves the grasp-wrench box at
                              worst over the knots (N or N m), 0 within it or without a box (the box
                              is a barrier of the cost too)
    sigma_min : float         the smallest ``sigma_min(J_i)`` over the arms and knots (the regularity
                              barrier keeps :data:`SIGMA_MARGIN`, less its softness); nan in plan files
                              of earlier versions
    restarted : bool          the solve was repeated with damped first steps (:func:`plan_task`);
                              ``iterations`` and ``solve_time`` count both solves
    """

    converged: bool
    iterations: int
    cost: float
    stop: float
    tolerance: float
    feasible: bool
    feasibility: float
    solve_time: float
    time_per_iteration: float
    derivatives: str
    limit_excess: float = 0.0
    box_excess: float = 0.0
    sigma_min: float = float("nan")
    restarted: bool = False


@dataclass
class Plan:
    """A planned motion of K knots (K + 1 states), arms stacked.

    Attributes
    ----------
    t : ndarray, shape (K + 1,)            s
    q, v : ndarray, shape (K + 1, nv)      rad, rad/s
    tau : ndarray, shape (K, nv)           N m, held over ``[t_k, t_k+1)``
    object_pose : ndarray, shape (K + 1, 7)  wMo, xyz + quaternion (x, y, z, w)
    report : SolveReport
    meta : dict                            scenario (:func:`coop_pin.sim.trajectory.scenario_meta`), task, weights
    """

    t: np.ndarray
    q: np.ndarray
    v: np.ndarray
    tau: np.ndarray
    object_pose: np.ndarray
    report: SolveReport
    meta: dict


def build_problem(system, task, dt=0.01, weights: CostWeights | None = None, grasp_wrench_limit=None,
                  baumgarte=BAUMGARTE, integrator="euler") -> crocoddyl.ShootingProblem:
    """The shooting problem of ``task`` (a :mod:`coop_pin.control.tasks` task) over ``[0, task.T]``.

    Parameters
    ----------
    system : CooperativeSystem      starts at rest at ``system.q0`` (closed on ``object_pose0``)
    task : callable                 ``task(t)`` -> ``ObjectSetpoint``; ``task.T`` its duration, s
    dt : float                      knot spacing, s
    weights : CostWeights
    grasp_wrench_limit : array_like, shape (6,), optional
        The box on each grasp's wrench in its EE frame, N and N m; None for none.
    baumgarte : (alpha, beta) or None
    integrator : str                a key of :data:`INTEGRATORS`
    """
    weights = CostWeights() if weights is None else weights
    dt = check.positive_number("dt", dt, "s")
    if integrator not in INTEGRATORS:
        raise InputError("integrator", integrator, f"one of {', '.join(INTEGRATORS)}")
    integrate = INTEGRATORS[integrator]
    K = int(round(task.T / dt))
    if K < 1:
        raise InputError("dt", dt, f"a step below the task's duration {task.T} s")
    shared = _shared_terms(system, weights, grasp_wrench_limit)
    running = []
    for k in range(K):
        sp = task(k * dt)
        terms = [C.ObjectPose(sp.pose, weights.object_pose), C.ObjectTwist(sp.twist, weights.object_twist)]
        terms += shared
        dam = ClosedChainActionModel(system, [t for t in terms if t.weight > 0], baumgarte)
        running.append(integrate(dam, dt))
    end = task(K * dt)
    terminal = [C.ObjectPose(end.pose, weights.terminal_pose), C.ObjectTwist(np.zeros(6), weights.terminal_twist)]
    terminal += [t for t in shared if t.name in ("closure", "joint_limits", "regularization", "regularity")]
    dam = ClosedChainActionModel(system, [t for t in terminal if t.weight > 0], baumgarte, terminal=True)
    x0 = np.r_[np.concatenate(system.q0), np.zeros(sum(a.nv for a in system.arms))]
    return crocoddyl.ShootingProblem(x0, running, crocoddyl.IntegratedActionModelEuler(dam, 0.0))


def _shared_terms(system, w: CostWeights, grasp_wrench_limit) -> list:
    """The terms every running knot has: torque, internal wrench, grasp box, closure, limits."""
    nv = sum(a.nv for a in system.arms)
    lower = np.concatenate([a.lower for a in system.arms])
    upper = np.concatenate([a.upper for a in system.arms])
    margin = POSITION_MARGIN * (upper - lower)
    vkeep = (1 - VELOCITY_MARGIN) * np.concatenate([a.velocity_limit for a in system.arms])
    x0 = np.r_[np.concatenate(system.q0), np.zeros(nv)]
    terms = [C.Torque(w.torque, torque_weights(system)),
             C.StateRegularization(1.0, np.r_[np.full(nv, w.posture), np.full(nv, w.joint_velocity)], x0),
             C.InternalWrench(w.internal_wrench, w.internal_components, system.N),
             C.StateBox(w.joint_limits, np.r_[lower + margin, -vkeep], np.r_[upper - margin, vkeep],
                        state_box_weights(system))]
    terms.append(C.Regularity(w.regularity, SIGMA_MARGIN, system.N))
    if system.N > 1:
        terms.append(C.ClosureDrift(w.closure, system.N))
    if grasp_wrench_limit is not None:
        limit = check.array("grasp_wrench_limit", grasp_wrench_limit, (6,))
        if not (limit > 0).all():
            raise InputError("grasp_wrench_limit", grasp_wrench_limit, "six limits > 0, [f; t] in N and N m")
        terms.append(C.GraspWrenchBox(w.grasp_wrench, limit, system.N))
    return terms


def torque_weights(system) -> np.ndarray:
    """The torque term's per-joint weights, ``1 / tau_lim_j^2`` (1/(N m)^2 or 1/N^2), arms stacked
    (nv,): the term then weighs each torque as the fraction of its URDF limit it takes, so a PR2
    torso's 1197 N of its 10000 N counts as 0.12, not as 1197 N m. A joint the URDF leaves without
    an effort limit is weighed by :data:`REFERENCE_EFFORT`.

    Raises
    ------
    InputError
        ``name="effort_limit"`` for a joint whose URDF effort limit is not > 0 (its torques could
        not move), naming the arm and the joint.
    """
    limits = _positive_limits(system, "effort_limit", "N m (or N)")
    return 1.0 / np.where(limits < UNBOUNDED, limits, REFERENCE_EFFORT) ** 2


def _positive_limits(system, name: str, unit: str) -> np.ndarray:
    """The arms' URDF limits ``name`` (``effort_limit``, ``velocity_limit``), stacked (nv,), after
    checking each is > 0 (an InputError naming the arm and the joint otherwise)."""
    for i, arm in enumerate(system.arms):
        bad = np.flatnonzero(~(getattr(arm, name) > 0))
        if bad.size:
            raise InputError(name, float(getattr(arm, name)[bad[0]]),
                             f"a limit > 0 {unit} for joint {arm.model.names[int(bad[0]) + 1]} "
                             f"of arm {i} ({arm.name}) in its URDF")
    return np.concatenate([getattr(a, name) for a in system.arms])


def state_box_weights(system) -> np.ndarray:
    """The joint-limit barrier's per-component weights, positions then velocities, arms stacked
    (2 nv,): 1 for each position; ``clip(v_ref / v_lim_j, 1, cap)`` for each velocity
    (:data:`REFERENCE_VELOCITY`, :data:`VELOCITY_WEIGHT_CAP`).

    The barrier (:class:`~coop_pin.optimal.costs.WeightedBarrier`) takes ``1/2 sum (w_j e_j)^2``
    of the excesses ``e_j``, so a joint slower than a Panda shoulder pays for its excess as the
    fraction of its limit it takes, up to ``cap^2`` times a Panda joint: the PR2 torso lift's
    0.013 m/s gets 30 (the four-arm rotation over 1, 2 and 3 s converges in 14, 29 and 29
    iterations within every limit; at the exact ratio, 167, in 12, 31 and 37, and at 50 ms knots
    over 1 s in 38 against 16). A faster joint keeps 1, so a plan of Pandas alone is unchanged; a
    joint the URDF leaves without a velocity limit (robots.UNBOUNDED) keeps 1. A velocity limit that
    is not > 0 is refused (InputError ``name="velocity_limit"``, naming the arm and the joint)."""
    vlim = _positive_limits(system, "velocity_limit", "rad/s (or m/s)")
    ratio = REFERENCE_VELOCITY / np.where(vlim < UNBOUNDED, vlim, REFERENCE_VELOCITY)
    return np.r_[np.ones(len(vlim)), np.clip(ratio, 1.0, VELOCITY_WEIGHT_CAP)]


def solve(problem, max_iter=100, progress=None, u0=None,
          regularization=None) -> tuple[crocoddyl.SolverBoxFDDP, SolveReport]:
    """Box-FDDP on ``problem`` from rest at ``x0`` with the torques ``u0`` (nu,) N m at every knot
    (by default the action model's ``quasiStatic``, the internal-free static torques), to
    Crocoddyl's default stopping criterion or ``max_iter`` iterations; ``regularization`` the
    backward pass's initial regularization (None: Crocoddyl's default, its ``reg_min``, passed as nan).

    ``progress``: as :func:`coop_pin.model.progress.progress_bar` (iterations and cost)."""
    solver = crocoddyl.SolverBoxFDDP(problem)
    x0 = problem.x0
    xs = [x0] * (problem.T + 1)
    us = problem.quasiStatic([x0] * problem.T) if u0 is None else [np.asarray(u0, float)] * problem.T
    with progress_bar(total=max_iter, desc="box-FDDP", unit="it", progress=progress) as bar:
        solver.setCallbacks([_ProgressCallback(bar)])
        start = time.perf_counter()
        done = solver.solve(xs, us, max_iter, False, np.nan if regularization is None else regularization)
        elapsed = time.perf_counter() - start
    iters = max(solver.iter, 1)
    converged = bool(done) and solver.isFeasible and solver.stop < solver.th_stop
    return solver, SolveReport(converged, int(solver.iter), float(solver.cost), float(solver.stop),
                               float(solver.th_stop), bool(solver.isFeasible), float(solver.ffeas), elapsed,
                               elapsed / iters, "exact")


class _ProgressCallback(crocoddyl.CallbackAbstract):
    """One tick of the progress bar per iteration, with the cost."""

    def __init__(self, bar):
        crocoddyl.CallbackAbstract.__init__(self)
        self.bar = bar

    def __call__(self, solver):
        self.bar.update(1)
        self.bar.set_postfix(cost=f"{solver.cost:.4g}", stop=f"{solver.stop:.2e}", refresh=False)


def plan_task(system, task, dt=0.01, weights: CostWeights | None = None, grasp_wrench_limit=None,
              max_iter=100, progress=None, baumgarte=BAUMGARTE, integrator="euler") -> Plan:
    """Plan ``task`` on ``system``: :func:`build_problem` (``integrator`` a key of
    :data:`INTEGRATORS`), then :func:`solve` from the standing start
    (:func:`~coop_pin.optimal.standing.standing_torques`); the :class:`Plan`.

    A plan that takes an arm deep into the regularity margin (``sigma_min`` below half of
    :data:`SIGMA_MARGIN` at a knot) has crossed a singular pose: at the standing start no barrier
    is active (their Hessians are zero), and a first step can carry an arm from one branch to the
    other in one iteration, a few knots inside the barrier being all it pays (the Panda-UR5 mixed
    lift at 20 ms knots flipped the UR5's elbow at iteration 0, through sigma_min = 0.001, at twice
    the cost of the plan that stays on its branch). Such a solve is repeated from the same start with damped
    first steps (:data:`DAMPED_REGULARIZATION`), and the damped solve's plan is returned, converged
    or not (the first crossed a singular pose); the report counts both solves' iterations and time
    (``restarted``), so they may add up to more than ``max_iter``.

    The plan is returned whether or not the solve converged: read ``plan.report.converged``."""
    from coop_pin.sim.trajectory import scenario_meta

    weights = CostWeights() if weights is None else weights
    problem = build_problem(system, task, dt, weights, grasp_wrench_limit, baumgarte, integrator)
    u0 = standing_torques(system, np.concatenate(system.q0))
    nv = problem.runningModels[0].differential.nu
    solver, report = solve(problem, max_iter, progress, u0)
    xs = np.array(solver.xs)
    if (sigma := sigma_min(system, xs[:, :nv])) < SIGMA_MARGIN / 2:
        first = report
        solver, report = solve(problem, max_iter, progress, u0, DAMPED_REGULARIZATION)
        iters, elapsed = first.iterations + report.iterations, first.solve_time + report.solve_time
        report = replace(report, iterations=iters, solve_time=elapsed, time_per_iteration=elapsed / max(iters, 1),
                         restarted=True)
        xs = np.array(solver.xs)
        sigma = sigma_min(system, xs[:, :nv])
    poses = np.array([_xyzquat(system, x[:nv]) for x in xs])
    meta = {**scenario_meta(system), "task": task.name, "task_T": float(task.T), "dt": float(dt),
            "weights": asdict(weights), "baumgarte": None if baumgarte is None else list(baumgarte),
            "integrator": integrator,
            "grasp_wrench_limit": None if grasp_wrench_limit is None else list(map(float, grasp_wrench_limit))}
    us = np.array(solver.us)
    report = replace(report, limit_excess=limit_excess(system, xs[:, :nv], xs[:, nv:], us),
                     box_excess=box_excess(system, xs, us, grasp_wrench_limit), sigma_min=sigma)
    return Plan(dt * np.arange(len(xs)), xs[:, :nv], xs[:, nv:], us, poses, report, meta)


def sigma_min(system, Q) -> float:
    """The smallest ``sigma_min(J_i)`` (2.3) over the arms at the stacked joint positions ``Q``
    (K + 1, nv) of the knots."""
    cols = arm_columns(system)
    return min(arm.sigma_min(q[c]) for q in Q for arm, c in zip(system.arms, cols))


def limit_excess(system, Q, V, tau) -> float:
    """The largest excess of stacked joint positions ``Q``, velocities ``V`` (K + 1, nv) and torques
    ``tau`` (K, nv) over the URDF's limits (rad, rad/s, N m; 0 when every one is within)."""
    stack = lambda name: np.concatenate([getattr(arm, name) for arm in system.arms])   # noqa: E731
    excess = [Q - stack("upper"), stack("lower") - Q, np.abs(V) - stack("velocity_limit"),
              np.abs(tau) - stack("effort_limit")]
    return float(max(0.0, *(e.max() for e in excess)))


def box_excess(system, xs, us, grasp_wrench_limit) -> float:
    """The largest excess (N or N m) of a grasp's wrench in its EE frame over ``grasp_wrench_limit``
    (6,) at the running knots ``(xs[k], us[k])``, 0 within the box or without one (None).

    The wrenches are Gauss' (2.47) without the planner's closure stabilization, as the plan's
    trajectory (:func:`~coop_pin.optimal.plan_file.plan_trajectory`) and the plant read them: the
    stabilized ones, which the box's barrier sees, differ where the knots leave the closure."""
    if grasp_wrench_limit is None:
        return 0.0
    box = C.GraspWrenchBox(1.0, grasp_wrench_limit, system.N)
    bound = np.tile(box.limit, system.N)
    return float(max(0.0, *((np.abs(box.residual(Knot(system, x, u, None))) - bound).max() for x, u in zip(xs, us))))


def _xyzquat(system, Q) -> np.ndarray:
    import pinocchio as pin

    split = np.cumsum([a.nv for a in system.arms])[:-1]
    return pin.SE3ToXYZQUAT(system.object_pose(np.split(Q, split)))
