"""Joint-space closed-chain DAE (2.58)-(2.61), assembled and solved densely.

Unknowns ``(ddq, x_dd_o, h)`` with ``h`` the stacked wrenches ON the end effectors (2.61),
so the multiplier enters the arm equations with a plus sign:

    Lambda ddq - J^T h              = tau - Gamma            (2.4) with contact
    M_o x_dd_o + G h                = -C_o x_dot_o - h_g      (2.25), object receives -h (2.42)
    J ddq - G^T x_dd_o              = b' - Jdot v             (2.32), (2.36), classical

The printed (2.58) has ``+J^T``, ``-G`` (so its lambda is ``-h``, the wrench on the object,
contradicting (2.61)), the right side ``x_dot_o - C_o`` (for ``-C_o x_dot_o - h_g``) and in
(2.59) a ``+`` on the ``Jdot xi_dot`` term and ``G`` for ``G^T``; docs/errata.md.
"""

from __future__ import annotations

import numpy as np

from coop_pin.dynamics.closed_chain_terms import ChainTerms
from coop_pin.dynamics.records import ConstrainedDynamics


def kkt_matrix(terms: ChainTerms):
    """KKT matrix and right side of the corrected (2.58) for torques set later.

    Returns
    -------
    K : ndarray, shape (n_tot + 6 + 6N, n_tot + 6 + 6N)
    offsets : ndarray, shape (N + 1,)  start of each arm's ddq block
    """
    N, nv = terms.N, terms.nv
    offsets = np.concatenate([[0], np.cumsum(nv)])
    n = offsets[-1]
    size = n + 6 + 6 * N
    K = np.zeros((size, size))
    K[n:n + 6, n:n + 6] = terms.M_o
    for i, k in enumerate(nv):
        s, c = slice(offsets[i], offsets[i] + k), slice(n + 6 + 6 * i, n + 12 + 6 * i)
        K[s, s] = terms.Lambda[i, :k, :k]
        K[s, c] = -terms.J[i, :, :k].T
        K[c, s] = terms.J[i, :, :k]
        K[n:n + 6, c] = terms.Gb[i]
        K[c, n:n + 6] = -terms.Gb[i].T
    return K, offsets


def kkt_dynamics(terms: ChainTerms, T) -> ConstrainedDynamics:
    """Solve the corrected closed-chain DAE (2.58) for ``(ddq, x_dd_o, h)`` (dense LU).

    Parameters
    ----------
    terms : ChainTerms
    T : ndarray, shape (sum nv,)   stacked joint torques, N m
    """
    K, offsets = kkt_matrix(terms)
    N, nv, n = terms.N, terms.nv, offsets[-1]
    rhs = np.concatenate(
        [T[offsets[i]:offsets[i + 1]] - terms.Gamma[i, :k] for i, k in enumerate(nv)]
        + [terms.h_o_sigma, (terms.b - terms.bias).ravel()]
    )
    x = np.linalg.solve(K, rhs)
    ddq = [x[offsets[i]:offsets[i + 1]] for i in range(N)]
    a_o, h = x[n:n + 6], x[n + 6:].reshape(N, 6)
    ee_acc = np.array([terms.J[i, :, :k] @ ddq[i] for i, k in enumerate(nv)]) + terms.bias
    return ConstrainedDynamics(
        ddq=ddq,
        object_acceleration=a_o,
        wrenches=h,
        object_wrench=terms.M_o @ a_o - terms.h_o_sigma,
        ee_accelerations=ee_acc,
        method="kkt",
    )
