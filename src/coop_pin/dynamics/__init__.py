"""Cooperative closed-chain dynamics: one entry point, three independent formulations.

- ``"gauss"``: task-space Gauss principle (2.46)-(2.47), structured O(N) solve (:mod:`.gauss`);
- ``"kkt"``: the joint-space closed-chain DAE (2.58)-(2.61), dense KKT solve (:mod:`.kkt`);
- ``"pinocchio"``: Pinocchio's ``constraintDynamics`` on one combined model (:mod:`.pinocchio_ref`).

All return a :class:`ConstrainedDynamics` in this project's convention: world axes, classical
accelerations, ``h_i`` the wrench on end effector i at its origin.
"""

from __future__ import annotations

import numpy as np

from .gauss import gauss_dynamics, interaction_wrenches_dense, interaction_wrenches_lemma1, solve_object_level
from .kkt import kkt_dynamics
from .object_level import ObjectLevelModel, ObjectState
from .pinocchio_ref import pinocchio_dynamics
from .records import ConstrainedDynamics, ObjectLevelResult
from .terms import ChainTerms, chain_terms

METHODS = ("gauss", "kkt", "pinocchio")
UNKNOWN_METHOD = "unknown method {method!r}; expected one of {methods}"
WRONG_COUNT = "{name} has {got} entries; expected one array per arm (N = {N})"
WRONG_SHAPE = "{name}[{i}] has shape {shape}; expected ({n},) for arm {i} ({arm!r})"
NON_FINITE = "{name}[{i}] of arm {i} ({arm!r}) is not finite: {value}"
BAD_BAUMGARTE = "baumgarte must be None or (alpha, beta) with finite alpha, beta >= 0; got {value!r}"

__all__ = [
    "METHODS", "ChainTerms", "ObjectLevelModel", "ObjectState", "ConstrainedDynamics", "ObjectLevelResult", "chain_terms", "constrained_dynamics",
    "gauss_dynamics", "interaction_wrenches_dense", "interaction_wrenches_lemma1", "kkt_dynamics",
    "pinocchio_dynamics", "solve_object_level",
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
        its ``singular_tol`` (M^Lambda (2.10) and the wrenches are then not unique).

    Returns
    -------
    ConstrainedDynamics
    """
    if method not in METHODS:
        raise ValueError(UNKNOWN_METHOD.format(method=method, methods=METHODS))
    q, v, tau = (_per_arm(system, x, name) for x, name in ((q, "q"), (v, "v"), (tau, "tau")))
    baumgarte = _check_baumgarte(baumgarte)
    if method == "pinocchio":
        if check_regular:
            for arm, qi in zip(system.arms, q):
                arm.check_regular(arm.jacobian(qi))
        return pinocchio_dynamics(system, q, v, tau, baumgarte)
    terms = chain_terms(system, q, v, baumgarte)
    if check_regular:
        for arm, Ji in zip(system.arms, terms.J):
            arm.check_regular(Ji[:, :arm.nv])
    tau_pad = np.zeros_like(terms.Gamma)
    for i, ti in enumerate(tau):
        tau_pad[i, :len(ti)] = ti
    return (gauss_dynamics if method == "gauss" else kkt_dynamics)(terms, tau_pad)


def _per_arm(system, x, name):
    if len(x) != system.N:
        raise ValueError(WRONG_COUNT.format(name=name, got=len(x), N=system.N))
    out = []
    for i, (arm, xi) in enumerate(zip(system.arms, x)):
        xi = np.asarray(xi, dtype=float)
        if xi.shape != (arm.nv,):
            raise ValueError(WRONG_SHAPE.format(name=name, i=i, shape=xi.shape, n=arm.nv, arm=arm.name))
        if not np.all(np.isfinite(xi)):
            raise ValueError(NON_FINITE.format(name=name, i=i, arm=arm.name, value=xi))
        out.append(xi)
    return out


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
