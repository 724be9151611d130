"""The one entry point of the closed-chain dynamics: input checks, then one of three formulations.

- ``"gauss"``: task-space Gauss principle (2.46)-(2.47), structured O(N) solve: the compiled
  kernel of :mod:`.compiled` where ``coop_pin.kernels.compiled("gauss")``, else the Python
  reference of :mod:`.gauss`;
- ``"kkt"``: the joint-space closed-chain DAE (2.58)-(2.61), dense KKT solve (:mod:`.kkt`);
- ``"pinocchio"``: Pinocchio's ``constraintDynamics`` on one combined model (:mod:`.pinocchio_ref`).

All return a :class:`~coop_pin.dynamics.records.ConstrainedDynamics` in this project's
convention: world axes, classical accelerations, ``h_i`` the wrench on end effector i at its origin.
"""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin

from coop_pin import kernels
from coop_pin.dynamics import compiled
from coop_pin.dynamics.closed_chain_terms import chain_terms
from coop_pin.dynamics.gauss import gauss_dynamics
from coop_pin.dynamics.kkt import kkt_dynamics
from coop_pin.dynamics.pinocchio_ref import pinocchio_dynamics
from coop_pin.dynamics.records import ConstrainedDynamics
from coop_pin.dynamics.regularity import check_regular_arms
from coop_pin.dynamics.stack import stack_for
from coop_pin.model import checks as check
from coop_pin.model.errors import InputError

METHODS = ("gauss", "kkt", "pinocchio")

def constrained_dynamics(system, q, v, tau, method: str = "gauss", baumgarte=None, check_regular: bool = True,
                         object_wrench=None) -> ConstrainedDynamics:
    """Joint and object accelerations and EE wrenches of the closed chain at ``(q, v, tau)``.

    Parameters
    ----------
    system : CooperativeSystem
    q, v : list of ndarray, shape (nv_i,)
        Joint positions (rad) and velocities (rad/s) per arm; the object state follows from
        arm 1 and its grasp. The state should satisfy the closure (or be close to it).
    tau : list of ndarray, shape (nv_i,)
        Joint torques, N m.
    method : {"gauss", "kkt", "pinocchio"}
    baumgarte : (alpha, beta) or None
        Constraint stabilization ``e_dd + alpha e_dot + beta e = 0`` of the closure error of
        arms 2..N (1/s and 1/s^2). For ``"pinocchio"`` these are its corrector gains.
    check_regular : bool
        Raise :class:`~coop_pin.model.arm.SingularPoseError` when an arm's sigma_min(J) is below
        its ``singular_tol`` (M^Lambda (2.10) and the task-space solve do not exist there;
        ``"kkt"`` and ``"pinocchio"`` still solve with ``False``). Gauss decides by a trace
        bound on the M^Lambda_i it computes anyway and runs the exact test only where that is
        inconclusive (:mod:`.regularity`); kkt and pinocchio run the exact test.
    object_wrench : array_like, shape (6,), optional
        External (disturbance) wrench ``h_tilde_o`` on the object (2.25), (2.28): ``[f; t]``
        at the object COM, world axes, N and N m. Then ``h_o = M_o x_dd_o - h_o^Sigma`` still
        is the wrench of the arms alone and ``h_o + G h = 0`` (2.43) holds.

    Returns
    -------
    ConstrainedDynamics

    Raises
    ------
    InputError
        For an unknown ``method`` or a malformed argument (``name`` says which: ``"v"``,
        ``"tau[1]"``, ``"baumgarte"``, ``"object_wrench"``).
    """
    check.one_of("method", method, METHODS)
    stack = stack_for(system)
    baumgarte, object_wrench = check_baumgarte(baumgarte), check_object_wrench(object_wrench)
    if method == "gauss" and kernels.compiled("gauss"):        # the kernel reads float64 arrays itself
        result = compiled.per_arm_gauss_dynamics(system, stack, q, v, tau, baumgarte, check_regular, object_wrench)
        if result is not None:
            return result
    Q, V, T = stacked_inputs(system, q, v, tau, stack.nv)
    return stacked_dynamics(system, Q, V, T, method, baumgarte, check_regular, object_wrench, stack)


def stacked_dynamics(system, Q, V, T, method, baumgarte, check_regular, object_wrench,
                     stack=None) -> ConstrainedDynamics:
    """:func:`constrained_dynamics` for inputs already checked: stacked ``Q, V, T`` (sum nv,) from
    :func:`stacked_inputs`, ``method`` in :data:`METHODS`, ``baumgarte`` and ``object_wrench``
    from :func:`check_baumgarte`, :func:`check_object_wrench`; ``stack``: ``stack_for(system)``
    if the caller holds it (one cache lookup fewer). The simulator's hot path: it
    validates once per step and calls this at every integrator stage."""
    if method == "gauss":
        gauss = compiled.compiled_gauss_dynamics if kernels.compiled("gauss") else gauss_dynamics
        return gauss(system, Q, V, T, baumgarte, check_regular, object_wrench,
                     stack_for(system) if stack is None else stack)
    if method == "kkt":
        terms = chain_terms(system, Q, V, baumgarte, object_wrench)
        if check_regular:
            check_regular_arms(system, terms.J)
        return kkt_dynamics(terms, T)
    if check_regular:
        stack = stack_for(system) if stack is None else stack
        pin.computeJointJacobians(stack.model, stack.data, Q)
        check_regular_arms(system, stack.jacobians())
    return pinocchio_dynamics(system, Q, V, T, baumgarte, object_wrench)


def stacked_inputs(system, q, v, tau, nv=None):
    """Per-arm ``q, v, tau`` (lists of (nv_i,)) -> three float vectors of length sum(nv), or an
    :class:`~coop_pin.model.errors.InputError` naming the list (``"v"``: not one entry per arm)
    or the entry (``"v[1]"``: wrong shape or not finite). ``nv``: the list of the arms' ``nv``
    if the caller holds it (else read from the cached stack)."""
    return _stacked(system, stack_for(system).nv if nv is None else nv, q, v, tau)


def _stacked(system, nv, q, v, tau):
    """Per-arm arrays -> three float vectors of length sum(nv), with clear errors for bad input."""
    for x, name in ((q, "q"), (v, "v"), (tau, "tau")):
        if len(x) != system.N:
            raise InputError(name, x, f"one array per arm (N = {system.N})")
    try:
        flat = np.concatenate([*q, *v, *tau])
        ok = flat.ndim == 1 and list(map(len, q)) == nv and list(map(len, v)) == nv and list(map(len, tau)) == nv
    except (ValueError, TypeError):
        ok = False
    if not ok or not math.isfinite(flat.sum()):    # a finite sum is a cheap proof that every entry is finite
        if ok and np.isfinite(flat).all():
            return _split3(flat)
        for x, name in ((q, "q"), (v, "v"), (tau, "tau")):
            _check_per_arm(system, x, name)
    return _split3(flat)


def _split3(flat):
    n = len(flat) // 3
    flat = flat.astype(float, copy=False)
    return flat[:n], flat[n:2 * n], flat[2 * n:]


def _check_per_arm(system, x, name) -> None:
    """Only on the error path: find the first entry ``x[i]`` that is not a finite (nv_i,) array."""
    for i, (arm, xi) in enumerate(zip(system.arms, x)):
        check.array(f"{name}[{i}]", xi, (arm.nv,))


def check_baumgarte(value):
    """``None`` or ``(alpha, beta)`` as floats; else :class:`~coop_pin.model.errors.InputError`."""
    if value is None:
        return None
    try:
        alpha, beta = (float(x) for x in value)
        ok = np.isfinite(alpha) and np.isfinite(beta) and alpha >= 0 and beta >= 0
    except (TypeError, ValueError):
        ok = False
    if not ok:
        raise InputError("baumgarte", value, "None or (alpha, beta) with finite alpha, beta >= 0 (1/s, 1/s^2)")
    return alpha, beta


def check_object_wrench(value):
    """``None`` or a finite (6,) float array; else :class:`~coop_pin.model.errors.InputError`."""
    if value is None:
        return None
    try:
        w = np.asarray(value, dtype=float)
        ok = w.shape == (6,) and np.isfinite(w).all()
    except (TypeError, ValueError):
        ok = False
    if not ok:
        raise InputError("object_wrench", value, "None or a finite (6,) array [f; t] (N, N m)")
    return w
