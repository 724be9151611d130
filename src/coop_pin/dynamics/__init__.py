"""Cooperative closed-chain dynamics: one entry point, three independent formulations.

- ``"gauss"``: task-space Gauss principle (2.46)-(2.47), structured O(N) solve (:mod:`.gauss`);
- ``"kkt"``: the joint-space closed-chain DAE (2.58)-(2.61), dense KKT solve (:mod:`.kkt`);
- ``"pinocchio"``: Pinocchio's ``constraintDynamics`` on one combined model (:mod:`.pinocchio_ref`).

All return a :class:`ConstrainedDynamics` in this project's convention: world axes, classical
accelerations, ``h_i`` the wrench on end effector i at its origin.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin
from scipy.linalg.lapack import dpotrf

from ..arm import SingularPoseError
from .gauss import (TaskTerms, gauss_dynamics, interaction_wrenches_dense, interaction_wrenches_lemma1,
                    solve_object_level, task_terms)
from .kkt import kkt_dynamics
from .object_level import ObjectLevelModel, ObjectState
from .pinocchio_ref import pinocchio_dynamics
from .records import ConstrainedDynamics, ObjectLevelResult
from .stack import ArmStack, stack_for
from .terms import ChainTerms, ObjectTerms, chain_terms

METHODS = ("gauss", "kkt", "pinocchio")
UNKNOWN_METHOD = "unknown method {method!r}; expected one of {methods}"
WRONG_COUNT = "{name} has {got} entries; expected one array per arm (N = {N})"
WRONG_SHAPE = "{name}[{i}] has shape {shape}; expected ({n},) for arm {i} ({arm!r})"
NON_FINITE = "{name}[{i}] of arm {i} ({arm!r}) is not finite: {value}"
BAD_BAUMGARTE = "baumgarte must be None or (alpha, beta) with finite alpha, beta >= 0; got {value!r}"

__all__ = [
    "METHODS", "ArmStack", "ChainTerms", "ConstrainedDynamics", "ObjectLevelModel", "ObjectLevelResult",
    "ObjectState", "ObjectTerms", "TaskTerms", "chain_terms", "check_regular_arms", "constrained_dynamics",
    "gauss_dynamics", "interaction_wrenches_dense", "interaction_wrenches_lemma1", "kkt_dynamics",
    "pinocchio_dynamics", "solve_object_level", "stack_for", "task_terms",
]


def constrained_dynamics(system, q, v, tau, method: str = "gauss", baumgarte=None, check_regular: bool = True
                         ) -> ConstrainedDynamics:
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
        Raise :class:`~coop_pin.arm.SingularPoseError` when an arm's sigma_min(J) is below
        its ``singular_tol`` (M^Lambda (2.10) and the task-space solve do not exist there;
        ``"kkt"`` and ``"pinocchio"`` still solve with ``False``).

    Returns
    -------
    ConstrainedDynamics
    """
    if method not in METHODS:
        raise ValueError(UNKNOWN_METHOD.format(method=method, methods=METHODS))
    Q, V, T = _stacked(system, q, v, tau)
    baumgarte = _check_baumgarte(baumgarte)
    if method == "gauss":
        terms = task_terms(system, Q, V, T, baumgarte)
    elif method == "kkt":
        terms = chain_terms(system, Q, V, baumgarte)
    else:
        if check_regular:
            stack = stack_for(system)
            pin.computeJointJacobians(stack.model, stack.data, Q)
            check_regular_arms(system, stack.jacobians())
        return pinocchio_dynamics(system, Q, V, T, baumgarte)
    if check_regular:
        check_regular_arms(system, terms.J)
    return gauss_dynamics(terms) if method == "gauss" else kkt_dynamics(terms, T)


def check_regular_arms(system, J) -> None:
    """Raise :class:`~coop_pin.arm.SingularPoseError` for the first arm with sigma_min(J_i) < singular_tol.

    ``J`` : ndarray, shape (N, 6, n) (zero padding does not change the singular values).
    """
    stack = stack_for(system)
    JJt = J @ np.swapaxes(J, 1, 2)
    for i, A in enumerate(JJt - stack.singular_shift):   # Cholesky exists iff sigma_min(J_i) > tol_i
        if dpotrf(A)[1] != 0:
            sigma_min = float(np.sqrt(max(np.linalg.eigvalsh(JJt[i])[0], 0.0)))
            raise SingularPoseError(system.arms[i].name, sigma_min, float(stack.singular_tol[i]))


def _stacked(system, q, v, tau):
    """Per-arm arrays -> three float vectors of length sum(nv), with clear errors for bad input."""
    nv = stack_for(system).nv
    for x, name in ((q, "q"), (v, "v"), (tau, "tau")):
        if len(x) != system.N:
            raise ValueError(WRONG_COUNT.format(name=name, got=len(x), N=system.N))
    try:
        flat = np.concatenate([*q, *v, *tau])
        ok = flat.ndim == 1 and [len(x) for x in q] == nv and [len(x) for x in v] == nv and [len(x) for x in tau] == nv
    except (ValueError, TypeError):
        ok = False
    if not ok or not np.isfinite(flat).all():
        for x, name in ((q, "q"), (v, "v"), (tau, "tau")):
            _check_per_arm(system, x, name)
    n = len(flat) // 3
    flat = flat.astype(float, copy=False)
    return flat[:n], flat[n:2 * n], flat[2 * n:]


def _check_per_arm(system, x, name) -> None:
    for i, (arm, xi) in enumerate(zip(system.arms, x)):
        if np.shape(xi) != (arm.nv,):
            raise ValueError(WRONG_SHAPE.format(name=name, i=i, shape=np.shape(xi), n=arm.nv, arm=arm.name))
        if not np.isfinite(np.asarray(xi, dtype=float)).all():
            raise ValueError(NON_FINITE.format(name=name, i=i, arm=arm.name, value=np.asarray(xi)))


def _check_baumgarte(value):
    if value is None:
        return None
    try:
        alpha, beta = (float(x) for x in value)
    except (TypeError, ValueError):
        raise ValueError(BAD_BAUMGARTE.format(value=value)) from None
    if not (np.isfinite(alpha) and np.isfinite(beta) and alpha >= 0 and beta >= 0):
        raise ValueError(BAD_BAUMGARTE.format(value=value))
    return alpha, beta
