"""The closed-chain dynamics with their derivatives, as the planner consumes them.

The planner reads one record per knot: the values of ``constrained_dynamics(method="gauss")``
(``ddq``, ``object_acceleration``, the wrenches ``h``) and their Jacobians with respect to the
stacked joint positions, velocities and torques, the exact derivatives of
``system.dynamics_derivatives`` (:mod:`coop_pin.dynamics.derivatives`, docs/derivatives.md).
"""

from __future__ import annotations

import numpy as np


def dynamics_derivatives(system, Q, V, T, baumgarte=None):
    """The dynamics and their Jacobians at the stacked state ``Q, V`` (nv,) and torques ``T`` (nv,).

    ``system.dynamics_derivatives(q, v, tau, baumgarte=...)`` on the per-arm split of the stacked
    vectors: a :class:`~coop_pin.dynamics.records.DynamicsDerivatives` (``ddq`` (nv,),
    ``object_acceleration`` (6,), ``wrenches`` (N, 6), ``ddq_dq, ddq_dv, ddq_dtau`` (nv, nv),
    ``dh_dq, dh_dv, dh_dtau`` (6N, nv), ``da_o_dq, da_o_dv, da_o_dtau`` (6, nv)).
    """
    split = np.cumsum([arm.nv for arm in system.arms])[:-1]
    return system.dynamics_derivatives(np.split(Q, split), np.split(V, split), np.split(T, split),
                                       baumgarte=baumgarte)
