"""The closed-chain dynamics with their derivatives, as the planner consumes them.

The planner reads one record per knot: the values of ``constrained_dynamics(method="gauss")``
(``ddq``, ``object_acceleration``, the wrenches ``h``) and their Jacobians with respect to the
stacked joint positions, velocities and torques. Where the system has the exact derivatives
(``system.dynamics_derivatives``) they are used; otherwise :func:`finite_difference_derivatives`
differentiates Gauss' solve (2.47) numerically, in one batched call of
:func:`coop_pin.dynamics.batched_gauss.gauss_batch`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from coop_pin.dynamics.batched_gauss import gauss_batch

#: central-difference step in q (rad) and v (rad/s): ~ eps^(1/3) for O(1) states
FD_STEP = 1e-6
#: forward-difference step in tau (N m); ddq, h and a_o are affine in tau, so any step is exact
#: up to round-off
FD_TAU_STEP = 1.0


@dataclass
class DynamicsDerivatives:
    """Gauss' closed-chain dynamics at one state and their Jacobians (arms stacked).

    Attributes
    ----------
    ddq : ndarray, shape (nv,)                  joint accelerations, rad/s^2
    object_acceleration : ndarray, shape (6,)   ``[p_dd_o; w_dot_o]`` at the COM, world axes
    wrenches : ndarray, shape (N, 6)            ``h_i`` on EE i, ``[f; t]`` at its origin, world axes
    ddq_dq, ddq_dv, ddq_dtau : ndarray, shape (nv, nv)
    dh_dq, dh_dv, dh_dtau : ndarray, shape (6N, nv)    of ``h`` stacked ``[f_1; t_1; ...]``
    da_o_dq, da_o_dv, da_o_dtau : ndarray, shape (6, nv)
    """

    ddq: np.ndarray
    object_acceleration: np.ndarray
    wrenches: np.ndarray
    ddq_dq: np.ndarray
    ddq_dv: np.ndarray
    ddq_dtau: np.ndarray
    dh_dq: np.ndarray
    dh_dv: np.ndarray
    dh_dtau: np.ndarray
    da_o_dq: np.ndarray
    da_o_dv: np.ndarray
    da_o_dtau: np.ndarray


def dynamics_derivatives(system, Q, V, T, baumgarte=None):
    """The dynamics and their Jacobians at the stacked state ``Q, V`` (nv,) and torques ``T`` (nv,).

    Returns ``system.dynamics_derivatives(q, v, tau, baumgarte=...)`` (per-arm lists in,
    the exact derivatives) where the system has it, else :func:`finite_difference_derivatives`.
    Both records have the fields of :class:`DynamicsDerivatives`.
    """
    exact = getattr(system, "dynamics_derivatives", None)
    if exact is None:
        return finite_difference_derivatives(system, Q, V, T, baumgarte)
    split = np.cumsum([arm.nv for arm in system.arms])[:-1]
    return exact(np.split(Q, split), np.split(V, split), np.split(T, split), baumgarte=baumgarte)


def has_exact_derivatives(system) -> bool:
    """Whether :func:`dynamics_derivatives` runs the exact derivatives of the system."""
    return getattr(system, "dynamics_derivatives", None) is not None


def finite_difference_derivatives(system, Q, V, T, baumgarte=None) -> DynamicsDerivatives:
    """:class:`DynamicsDerivatives` by finite differences of Gauss (2.47): central in ``Q`` and
    ``V`` (step :data:`FD_STEP`), forward in ``T`` (:data:`FD_TAU_STEP`), all ``5 nv + 1``
    states in one :func:`~coop_pin.dynamics.batched_gauss.gauss_batch` call."""
    n = len(Q)
    I = np.eye(n)
    dQ = np.concatenate([np.zeros((1, n)), FD_STEP * I, -FD_STEP * I, np.zeros((3 * n, n))])
    dV = np.concatenate([np.zeros((2 * n + 1, n)), FD_STEP * I, -FD_STEP * I, np.zeros((n, n))])
    dT = np.concatenate([np.zeros((4 * n + 1, n)), FD_TAU_STEP * I])
    out = gauss_batch(system, Q + dQ, V + dV, T + dT, baumgarte=baumgarte)
    rows = np.hstack([out.ddq, out.wrenches.reshape(len(dQ), -1), out.object_acceleration])
    base = rows[0]
    d_dq = (rows[1:n + 1] - rows[n + 1:2 * n + 1]).T / (2 * FD_STEP)
    d_dv = (rows[2 * n + 1:3 * n + 1] - rows[3 * n + 1:4 * n + 1]).T / (2 * FD_STEP)
    d_dt = (rows[4 * n + 1:] - base).T / FD_TAU_STEP
    h = slice(n, n + 6 * system.N)
    a = slice(n + 6 * system.N, None)
    return DynamicsDerivatives(base[:n].copy(), base[a].copy(), base[h].reshape(system.N, 6),
                               d_dq[:n], d_dv[:n], d_dt[:n], d_dq[h], d_dv[h], d_dt[h],
                               d_dq[a], d_dv[a], d_dt[a])
