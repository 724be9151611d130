"""The planner's standing start: torques that hold the closed chain still at its first knot.

The thesis' internal-free load distribution where it keeps every joint within its URDF torque
limit; else the load distribution, of all that carry the object, whose largest torque-to-limit
ratio is least (a linear program). The four-arm plate needs the second: the internal-free
distribution asks 116 % of a PR2 joint's 30 N m at its start, the least ratio is 15 %.
"""

from __future__ import annotations

import numpy as np
from scipy.optimize import linprog

from coop_pin.control.coordination import desired_object_wrench, distribute_object_wrench
from coop_pin.control.loop import holding_torques
from coop_pin.control.tasks import ObjectSetpoint
from coop_pin.model.errors import ConvergenceError
from coop_pin.optimal.knot import Knot


def standing_torques(system, Q) -> np.ndarray:
    """Torques that hold the chain still at ``Q``, within the torque limits where any do, (nv,), N m.

    ``tau = g(q) + J^T h_bar`` (blocks ``tau_i = g_i(q_i) + J_i^T h_bar_i``) with ``h_bar`` the
    wrenches the EEs exert on the object, world axes at the EE origins, carrying it at rest:
    ``G h_bar = h_o``, ``h_o = [-m_o g; 0]`` (2.25)-(2.26). ``h_bar = G^+ h_o`` (3.16), free of
    internal wrench (:func:`internal_free_static_torques`), where
    those torques are within the URDF limits; else the ``h_bar`` of the linear program
    ``min s`` subject to ``|tau_j| <= s limit_j`` and ``G h_bar = h_o`` (it squeezes the object).

    Parameters
    ----------
    system : CooperativeSystem
    Q : ndarray, shape (nv,)   stacked joint positions of a closed chain, rad

    Raises
    ------
    ConvergenceError
        If the linear program finds no solution (HiGHS' status in the message).
    """
    limit = np.concatenate([arm.effort_limit for arm in system.arms])
    k, h_o, g, A = _at_rest(system, Q)
    free = g + A @ np.concatenate(distribute_object_wrench(k.G, h_o))
    if (np.abs(free) <= limit).all():
        return free
    n = A.shape[1]
    ratio = -limit[:, None]
    res = linprog(np.r_[np.zeros(n), 1.0], A_ub=np.block([[A, ratio], [-A, ratio]]), b_ub=np.r_[-g, g],
                  A_eq=np.c_[k.G, np.zeros(6)], b_eq=h_o, bounds=[(None, None)] * n + [(0.0, None)], method="highs")
    if res.status != 0:
        raise ConvergenceError(f"the standing start's linear program (HiGHS: {res.message})", res.nit, np.inf, 0.0,
                               False)
    return g + A @ res.x[:n]


def internal_free_static_torques(system, Q) -> np.ndarray:
    """The standing torques of the thesis' load distribution at rest, shape (nv,), N m.

    ``tau_i = g_i(q_i) + J_i^T h_bar_i`` with ``h_bar = G^+ h_o`` (3.16), Moore-Penrose
    ``G^+`` (3.25), and ``h_o = [-m_o g; 0]`` (2.25)-(2.26) the object wrench that holds it still:
    ``h_bar_i`` is the wrench EE i exerts on the object, world axes at the EE origin (``-h_bar_i``
    acts on the EE, (2.42)), so the chain's EE wrenches have no Ker(G) part (Theorem 1).

    Parameters
    ----------
    system : CooperativeSystem
    Q : ndarray, shape (nv,)   stacked joint positions of a closed chain, rad
    """
    k, h_o, g, A = _at_rest(system, Q)
    return g + A @ np.concatenate(distribute_object_wrench(k.G, h_o))


def _at_rest(system, Q):
    """The chain at rest at ``Q``: its :class:`~coop_pin.optimal.knot.Knot`, the object wrench
    ``h_o`` (6,) that holds the object still, the gravity torques ``g`` (nv,) and ``A`` (nv, 6N)
    with ``tau = g + A h_bar`` (blocks ``J_i^T``; ``h_bar`` the wrenches the EEs exert on the object,
    whose opposites act on the EEs (2.42))."""
    k = Knot(system, np.r_[Q, np.zeros(len(Q))], None, None)
    h_o = desired_object_wrench(system.object, ObjectSetpoint(0.0, k.wMo, np.zeros(6), np.zeros(6)), system.gravity)
    g = np.concatenate(holding_torques(system, k.q, [np.zeros_like(qi) for qi in k.q], [np.zeros(6)] * system.N))
    A = np.zeros((len(Q), 6 * system.N))
    for i, (c, J) in enumerate(zip(k.cols, k.J)):
        A[c, 6 * i:6 * i + 6] = J.T
    return k, h_o, g, A
