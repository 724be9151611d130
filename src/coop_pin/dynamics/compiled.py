"""The compiled kernels' Python side: Gauss behind ``constrained_dynamics(..., method="gauss")``,
the Simulator step, and the per-period terms of the arm controllers.

The extension ``coop_pin.kernels._kernels`` (``_core`` here; :mod:`coop_pin.kernels` loads it and
holds the switch to the references) is built from ``src/cpp/`` on Pinocchio's C++ API by the
project's install (setup.py; docs/compiled.md). Its ``GaussKernel`` is the structured solve
(2.46)-(2.47) of :func:`coop_pin.dynamics.gauss.gauss_dynamics`, step by step in C++; the
Python function stays the documented reference and the tests' oracle. A kernel owns a copy of
the stacked model, its ``Data`` and its scratch; each :class:`~coop_pin.dynamics.stack.ArmStack`
keeps one kernel per thread, so systems and threads share nothing.

:func:`arm_kernel` makes the ``_core.ArmKernel`` of one arm: the model terms a task-space
controller needs each control period (:mod:`coop_pin.control.task_space_tracking`), with
:class:`~coop_pin.model.arm.Arm`'s methods as the reference; :func:`position_impedance_kernel`
the ``_core.PositionImpedanceKernel`` that runs a whole period of
:class:`~coop_pin.control.position_impedance.PositionBasedImpedance`, and
:func:`coordinator_kernel` the ``_core.CoordinatorKernel`` of
:class:`~coop_pin.control.coordination.ObjectCoordinator`'s setpoints, whose Python code is
the reference of each.

Errors are the reference's: inputs are checked before the kernel runs (by the callers in
:mod:`.solve`, here for the batch); the kernel only flags what the Python side then decides
with the one regularity test (:func:`~coop_pin.dynamics.regularity.check_regular_arms`,
raising :class:`~coop_pin.model.errors.SingularPoseError`) or reports as
``numpy.linalg.LinAlgError``.

The callers decide, per call, by :func:`coop_pin.kernels.compiled` whether a kernel runs (the
extension built against this Pinocchio, and not switched to the reference); the functions here
assume it does.
"""

from __future__ import annotations

import numpy as np

from coop_pin.dynamics.gauss import object_matrix_error
from coop_pin.dynamics.records import ConstrainedDynamics
from coop_pin.dynamics.regularity import check_regular_arms
from coop_pin.dynamics.stack import stack_for
from coop_pin.kernels import EXTENSION as _core
from coop_pin.model.ik import MU0, MU_SCALE

CHECK_REGULARITY, SINGULAR_C, OBJECT_NOT_SPD = 1, 2, 4      # GaussStatus bits of src/cpp/coop_pin/gauss.hpp


def kernel_for(system, stack):
    """This thread's ``_core.GaussKernel`` of ``stack`` (= ``stack_for(system)``), made on first use
    and kept in ``stack.kernels`` (one per thread), so a rebuilt stack gets a fresh kernel."""
    local = stack.kernels
    try:
        return local.kernel
    except AttributeError:
        local.kernel = _core.GaussKernel(
            stack.model, list(stack.ee_frames), int(stack.object_frame), list(stack.nv),
            np.vstack([g.homogeneous for g in system.grasps]), float(system.object.mass),
            np.asarray(system.object.inertia, float), np.asarray(system.gravity, float),
            np.asarray(stack.singular_tol, float))
        return local.kernel


def compiled_gauss_dynamics(system, Q, V, T, baumgarte=None, check_regular: bool = True, object_wrench=None,
                            stack=None) -> ConstrainedDynamics:
    """:func:`~coop_pin.dynamics.gauss.gauss_dynamics` by the compiled kernel: same parameters
    (already checked), same result and errors, to round-off (<= 1e-12 relative, tests/test_compiled.py)."""
    stack = stack_for(system) if stack is None else stack
    kernel = kernel_for(system, stack)
    alpha, beta = (0.0, 0.0) if baumgarte is None else baumgarte
    out = kernel.solve(Q, V, T, alpha, beta, baumgarte is not None, object_wrench)
    return _result(system, stack, kernel, out, check_regular)


def per_arm_gauss_dynamics(system, stack, q, v, tau, baumgarte, check_regular: bool, object_wrench):
    """:func:`compiled_gauss_dynamics` on per-arm lists ``q, v, tau`` read by the kernel itself, or
    ``None`` when they are not lists of N finite float64 (nv_i,) arrays (then the caller checks
    and stacks them). ``baumgarte`` and ``object_wrench`` are checked by the caller."""
    kernel = kernel_for(system, stack)
    alpha, beta = (0.0, 0.0) if baumgarte is None else baumgarte
    out = kernel.solve_arms(q, v, tau, alpha, beta, baumgarte is not None, object_wrench)
    return None if out is None else _result(system, stack, kernel, out, check_regular)


def _result(system, stack, kernel, out, check_regular: bool) -> ConstrainedDynamics:
    """The kernel's tuple (fresh arrays, ddq per arm) as a record, after raising the reference's
    errors for its status bits."""
    ddq, a_o, h, h_o, a, K, status, _flagged = out
    if status:
        _raise_for_status(system, stack, kernel, status, check_regular)
    return ConstrainedDynamics(ddq, a_o, h, h_o, a, "gauss", K)


def _raise_for_status(system, stack, kernel, status: int, check_regular: bool) -> None:
    """The reference's errors for the kernel's status bits: the exact regularity test where the
    trace bound was inconclusive (SingularPoseError), then LinAlgError for what cannot be solved."""
    if check_regular and status & (CHECK_REGULARITY | SINGULAR_C):
        J = np.zeros((stack.N, 6, stack.n))
        for i, Ji in enumerate(kernel.jacobians()):
            J[i, :, :Ji.shape[1]] = Ji
        check_regular_arms(system, J)
    if status & SINGULAR_C:
        raise np.linalg.LinAlgError("an EE matrix J_i Lambda_i^-1 J_i^T is singular")
    if status & OBJECT_NOT_SPD:
        raise object_matrix_error()


def step_settings(rk4: bool, project: bool, project_tol: float, max_iter: int, baumgarte):
    """The fixed options of :func:`compiled_step`, converted once for many steps: RK4 (else
    semi-implicit Euler), projection with its IK tolerance and step count (and the IK damping
    ``MU0``, ``MU_SCALE`` of :mod:`coop_pin.model.ik`), Baumgarte gains (checked) or None."""
    alpha, beta = (0.0, 0.0) if baumgarte is None else baumgarte
    return _core.step_settings(bool(rk4), bool(project), float(project_tol), int(max_iter), MU0, MU_SCALE,
                               alpha, beta, baumgarte is not None)


def compiled_step(system, Q, V, T, dt: float, settings, object_wrench, check_regular: bool, per_arm: bool = False):
    """One :class:`~coop_pin.sim.simulator.Simulator` step in one kernel call.

    RK4 or semi-implicit Euler on the stacked ``(Q, V)`` (sum nv,) with Gauss (2.47) at every stage
    (``T`` and ``object_wrench`` held, Baumgarte terms as in ``constrained_dynamics``), then, if
    ``settings`` (:func:`step_settings`) say so, the positions of arms 2..N by the damped least
    squares of :mod:`coop_pin.model.ik` and the velocities by the kinetic-energy projection of
    ``ClosedChain.project_velocity``. Inputs are checked by the caller; with ``per_arm`` they are
    per-arm lists that the kernel reads itself if they are finite float64 (nv_i,) arrays.

    Returns
    -------
    (q_next, v_next, ConstrainedDynamics at the start state), or None
        ``q_next``, ``v_next``: lists of the arms' (nv_i,) arrays.
        None when ``per_arm`` inputs are anything else, or when a stage or the projection needs
        the exact regularity test or cannot factor a matrix: the caller then runs the step on
        the Python path, which checks, decides and raises.
    """
    stack = stack_for(system)
    kernel = kernel_for(system, stack)
    out = (kernel.step_arms if per_arm else kernel.step)(Q, V, T, dt, settings, object_wrench)
    if out is None or out[3]:
        return None
    return out[0], out[1], _result(system, stack, kernel, out[2], check_regular)


def arm_kernel(arm):
    """A new ``_core.ArmKernel`` of ``arm`` (:class:`~coop_pin.model.arm.Arm`).

    The kernel owns a copy of ``arm.model`` (taken now: edit the model before, as
    :meth:`Arm.derived <coop_pin.model.arm.Arm.derived>` does), its ``Data`` and its scratch, so a
    controller that makes its own kernel shares nothing with other controllers or threads. Its
    ``terms(q, v) -> (wMee, J (6, nv), Jdot v (6,), Lambda (nv, nv), Gamma (nv,))`` (float64
    inputs of the arm's sizes, not checked: Pinocchio rejects wrong sizes; world axes at the EE
    origin) is :meth:`Arm.ee_state` at ``a = 0``, :meth:`Arm.joint_inertia` and
    :meth:`Arm.nonlinear_effects` (2.3), (2.4), to <= 1e-12 relative (tests/test_compiled_control.py).
    """
    return _core.ArmKernel(arm.model, int(arm.ee_id))


def position_impedance_kernel(arm, model, params, gains, nullspace, dt: float, feedforward: int,
                              dynamic_inverse: bool, wrench_feedforward: bool):
    """A new ``_core.PositionImpedanceKernel``.

    Its ``period(q, v, h, wMdes, twist_d, acc_d, h_d, q_cmd, v_cmd, rest) -> (tau, a_cmd,
    q_cmd_next, v_cmd_next)`` is one call of
    :class:`~coop_pin.control.position_impedance.PositionBasedImpedance` (float64 arrays, not
    checked), to <= 1e-12 relative (tests/test_compiled_control.py). The kernel copies the Pinocchio
    models of ``arm`` (kinematics) and ``model`` (dynamics; ``model is arm`` shares one copy's
    role) and the settings now, and owns its ``Data`` and scratch.

    Parameters
    ----------
    arm, model : Arm
    params : ImpedanceParams
        ``M_inv``, ``D`` (6, 6), ``k``, ``kappa`` of (2.13)-(2.16).
    gains : JointGains
    nullspace : NullspacePosture
    feedforward : int
        Index into ``("motion", "full", "none")``.
    """
    return _core.PositionImpedanceKernel(
        arm.model, int(arm.ee_id), model.model, model is arm, np.asarray(params.M_inv, float),
        np.asarray(params.D, float),
        np.array([params.k, params.kappa, gains.kp, gains.kd, nullspace.k, nullspace.d, dt], dtype=float),
        int(feedforward), bool(dynamic_inverse), bool(wrench_feedforward))


def coordinator_kernel(obj, gravity, o_r, o_R, offsets, pinv_o, h_int_o):
    """A new ``_core.CoordinatorKernel``.

    Its ``setpoints(wMo_d, twist_o, acc_o) -> (poses, twists (N, 6), accelerations (N, 6),
    wrenches (N, 6))`` are :class:`~coop_pin.control.coordination.ObjectCoordinator`'s setpoints
    with the Moore-Penrose load distribution, outside a start blend, to <= 1e-12 relative
    (tests/test_compiled_control.py). The constants are copied now.

    Parameters
    ----------
    obj : RigidObject
    gravity : ndarray, shape (3,)
    o_r, offsets : ndarray, shape (N, 3)
    o_R : ndarray, shape (N, 3, 3)
    pinv_o : ndarray, shape (6N, 6)
    h_int_o : ndarray, shape (N, 6), or None
    """
    N = len(o_r)
    return _core.CoordinatorKernel(
        float(obj.mass), np.asarray(obj.inertia, float), np.asarray(gravity, float), np.asarray(o_r, float),
        np.asarray(o_R, float).reshape(3 * N, 3), np.asarray(offsets, float), np.asarray(pinv_o, float),
        np.zeros((0, 6)) if h_int_o is None else np.asarray(h_int_o, float))
