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
:mod:`.solve`, here for the batch), and the binding checks every array's shape again
(``ValueError`` naming the argument); the kernel only flags, in the ``status`` of its named
records (bits ``_core.GaussStatus``), what the Python side then decides with the one regularity
test (:func:`~coop_pin.dynamics.regularity.check_regular_arms`, raising
:class:`~coop_pin.model.errors.SingularPoseError`) or reports as ``numpy.linalg.LinAlgError``
(a matrix it could not factor, a singular pose under ``check_regular=False``, a solve that threw).

The callers decide, per call, by :func:`coop_pin.kernels.compiled` whether a kernel runs (the
extension built against this Pinocchio, and not switched to the reference); the functions here
assume it does.
"""

from __future__ import annotations

import numpy as np

from coop_pin.dynamics.gauss import gauss_dynamics, object_matrix_error
from coop_pin.dynamics.records import ConstrainedDynamics, DynamicsDerivatives
from coop_pin.dynamics.regularity import check_regular_arms
from coop_pin.dynamics.stack import stack_for
from coop_pin.kernels import EXTENSION as _core
from coop_pin.model.ik import MU0, MU_SCALE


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
    return _result(system, stack, kernel, out, check_regular, (Q, V, T, baumgarte, object_wrench))


def compiled_derivatives(system, stack, q, v, tau, baumgarte, object_wrench, stacked: bool = False):
    """:func:`~coop_pin.dynamics.derivatives.dynamics_derivatives` by the compiled kernel
    (derivatives.hpp): the kernel's ``_core.DerivativesSolution`` at per-arm lists ``q, v, tau``
    that it reads itself, or (``stacked``) at checked stacked vectors ``(sum nv,)``; ``None`` when
    the lists are not N finite float64 (nv_i,) arrays (then the caller checks and stacks them).
    ``baumgarte`` and ``object_wrench`` are checked by the caller. Agreement with the reference
    <= 1e-10 relative (tests/test_compiled_derivatives.py)."""
    kernel = kernel_for(system, stack)
    alpha, beta = (0.0, 0.0) if baumgarte is None else baumgarte
    call = kernel.derivatives if stacked else kernel.derivatives_arms
    return call(q, v, tau, alpha, beta, baumgarte is not None, object_wrench)


def derivatives_record(out) -> DynamicsDerivatives:
    """The kernel's ``_core.DerivativesSolution`` of status 0 as the public record (its arrays, no copy)."""
    return DynamicsDerivatives(out.ddq, out.a_o, out.h, out.ddq_dq, out.ddq_dv, out.ddq_dtau, out.dh_dq, out.dh_dv,
                               out.dh_dtau, out.da_o_dq, out.da_o_dv, out.da_o_dtau)


def per_arm_gauss_dynamics(system, stack, q, v, tau, baumgarte, check_regular: bool, object_wrench):
    """:func:`compiled_gauss_dynamics` on per-arm lists ``q, v, tau`` read by the kernel itself, or
    ``None`` when they are not lists of N finite float64 (nv_i,) arrays (then the caller checks
    and stacks them). ``baumgarte`` and ``object_wrench`` are checked by the caller."""
    kernel = kernel_for(system, stack)
    alpha, beta = (0.0, 0.0) if baumgarte is None else baumgarte
    out = kernel.solve_arms(q, v, tau, alpha, beta, baumgarte is not None, object_wrench)
    return None if out is None else _result(system, stack, kernel, out, check_regular,
                                            (q, v, tau, baumgarte, object_wrench))


def _result(system, stack, kernel, out, check_regular: bool, state) -> ConstrainedDynamics:
    """The kernel's ``_core.GaussSolution`` as a record, after raising the reference's errors for
    its status bits (``_core.GaussStatus``).

    An arm the kernel flags (``CHECK_REGULARITY``: its trace bound inconclusive, or ``C_i`` not
    positive definite) under ``check_regular=False`` is decided by the reference itself, which
    solves ``state = (q, v, tau, baumgarte, object_wrench)`` (stacked or per arm, checked): near a
    singular pose the two inverses of ``C_i`` differ beyond round-off, and at an exactly singular
    one the reference raises LinAlgError where the kernel's Cholesky of ``B_i B_i^T`` may succeed.
    """
    if out.status:
        bits = _core.GaussStatus
        if not check_regular and out.status & bits.CHECK_REGULARITY and not out.status & bits.KERNEL_FAILED:
            q, v, tau, baumgarte, object_wrench = state
            return gauss_dynamics(system, np.hstack(q), np.hstack(v), np.hstack(tau), baumgarte,
                                  False, object_wrench, stack)
        _raise_for_status(system, stack, kernel, out.status, check_regular)
    return ConstrainedDynamics(out.ddq, out.a_o, out.h, out.h_o, out.a, "gauss", out.K)


def _raise_for_status(system, stack, kernel, status: int, check_regular: bool) -> None:
    """The reference's errors for the kernel's status bits (``_core.GaussStatus``): LinAlgError
    for a solve that threw, the exact regularity test where the trace bound was inconclusive or an
    EE matrix ``C_i`` is singular (SingularPoseError), then LinAlgError for what cannot be solved."""
    bits = _core.GaussStatus
    if status & bits.KERNEL_FAILED:
        raise np.linalg.LinAlgError(f"the compiled Gauss solve failed: {kernel.last_error}")
    if check_regular and status & (bits.CHECK_REGULARITY | bits.SINGULAR_C):
        J = np.zeros((stack.N, 6, stack.n))
        for i, Ji in enumerate(kernel.jacobians()):
            J[i, :, :Ji.shape[1]] = Ji
        check_regular_arms(system, J)
    if status & bits.SINGULAR_C:
        raise np.linalg.LinAlgError("an EE matrix J_i Lambda_i^-1 J_i^T is singular (a singular pose)")
    if status & bits.OBJECT_NOT_SPD:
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
    if out is None or out.status:
        return None
    return out.q, out.v, _result(system, stack, kernel, out.first, check_regular, None)   # status 0: no state read


def arm_kernel(arm):
    """A new ``_core.ArmKernel`` of ``arm`` (:class:`~coop_pin.model.arm.Arm`).

    The kernel owns a copy of ``arm.model`` (taken now: edit the model before, as
    :meth:`Arm.derived <coop_pin.model.arm.Arm.derived>` does), its ``Data`` and its scratch, so a
    controller that makes its own kernel shares nothing with other controllers or threads. Its
    ``terms(q, v) -> _core.ArmTerms(wMee, J (6, nv), Jdot_v (6,), Lambda (nv, nv), Gamma (nv,))``
    (q (nq,), v (nv,); a wrong size is a ValueError naming it; world axes at the EE origin) is
    :meth:`Arm.ee_state` at ``a = 0``, :meth:`Arm.joint_inertia` and
    :meth:`Arm.nonlinear_effects` (2.3), (2.4), to <= 1e-12 relative (tests/test_compiled_control.py).
    """
    return _core.ArmKernel(arm.model, int(arm.ee_id))


def position_impedance_kernel(arm, model, params, gains, nullspace, dt: float, feedforward: str,
                              dynamic_inverse: bool, wrench_feedforward: bool):
    """A new ``_core.PositionImpedanceKernel``.

    Its ``period(q, v, h, wMdes, twist_d, acc_d, h_d, q_cmd, v_cmd, rest) ->
    _core.ImpedancePeriod(tau, a_cmd, q_cmd, v_cmd)`` (the commanded state after the period) is one
    call of :class:`~coop_pin.control.position_impedance.PositionBasedImpedance` (float64 arrays;
    a wrong size is a ValueError naming it), to <= 1e-12 relative (tests/test_compiled_control.py).
    The kernel copies the Pinocchio models of ``arm`` (kinematics) and ``model`` (dynamics;
    ``model is arm`` shares one copy's role) and the settings now, and owns its ``Data`` and scratch.

    Parameters
    ----------
    arm, model : Arm
    params : ImpedanceParams
        ``M_inv``, ``D`` (6, 6), ``k``, ``kappa`` of (2.13)-(2.16).
    gains : JointGains
    nullspace : NullspacePosture
    feedforward : {"motion", "full", "none"}
        The mode, a name of ``_core.FeedForward``.
    """
    return _core.PositionImpedanceKernel(
        arm.model, int(arm.ee_id), model.model, model is arm, np.asarray(params.M_inv, float),
        np.asarray(params.D, float),
        np.array([params.k, params.kappa, gains.kp, gains.kd, nullspace.k, nullspace.d, dt], dtype=float),
        _core.FeedForward.names[feedforward], bool(dynamic_inverse), bool(wrench_feedforward))


def coordinator_kernel(obj, gravity, o_r, o_R, offsets, pinv_o, h_int_o):
    """A new ``_core.CoordinatorKernel``.

    Its ``setpoints(wMo_d, twist_o, acc_o) -> _core.CoordinatorSetpoints(poses, twists (N, 6),
    accelerations (N, 6), wrenches (N, 6))`` are :class:`~coop_pin.control.coordination.ObjectCoordinator`'s setpoints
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
