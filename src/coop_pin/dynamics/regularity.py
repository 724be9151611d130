"""Regularity of the arms: ``sigma_min(J_i) >= singular_tol_i`` (M^Lambda (2.10) exists).

Two tests of the same condition:

- :func:`check_regular_arms`, exact: the one test of :func:`coop_pin.model.arm.check_regular_jacobians`
  (a batched Cholesky factor of ``J_i J_i^T - tol_i^2 I`` exists iff ``sigma_min(J_i) > tol_i``)
  with the stack's precomputed ``tol_i^2 I``;
- :func:`regular_by_trace_bound`, a sufficient condition from what the Gauss solve computes
  anyway. With ``C_i = J_i Lambda_i^-1 J_i^T`` and ``x`` the left singular vector of
  ``sigma_min(J_i)``, ``lambda_min(C_i) <= x^T C_i x <= lambda_max(Lambda_i^-1) sigma_min^2``,
  and for SPD matrices ``lambda_max <= trace``, so

      sigma_min(J_i)^2 >= lambda_min(C_i) / lambda_max(Lambda_i^-1)
                       >= 1 / (trace(M^Lambda_i) trace(Lambda_i^-1)).

  When ``trace(M^Lambda_i) trace(Lambda_i^-1) < 1 / tol_i^2`` the arm is regular; otherwise
  the exact test decides. For the scenarios' arms at their initial poses the product is
  0.001-0.1 of the threshold, so the exact test runs only near singular poses.
"""

from __future__ import annotations

from coop_pin.dynamics.stack import stack_for
from coop_pin.model.arm import check_regular_jacobians


def check_regular_arms(system, J) -> None:
    """Raise :class:`~coop_pin.model.errors.SingularPoseError` for the first arm with sigma_min(J_i) < singular_tol.

    ``J`` : ndarray, shape (N, 6, n), world axes (zero padding does not change the singular values).
    """
    stack = stack_for(system)
    check_regular_jacobians(J, stack.singular_tol, (arm.name for arm in system.arms), stack.singular_shift)


def regular_by_trace_bound(stack, M, Lambda_inv) -> bool:
    """True if ``0 < trace(M_i) trace(Lambda_inv_i) < 1 / tol_i^2`` for every arm (then all are regular).

    ``M`` : (N, 6, 6) apparent inertias ``(J Lambda^-1 J^T)^-1`` as computed; ``Lambda_inv`` :
    (N, n, n). At an exactly singular ``C_i`` the computed inverse is dominated by
    ``u u^T / p`` with a round-off pivot ``p`` of either sign, so its trace is huge or negative:
    both fail the test, which is why the lower bound 0 is checked too.
    """
    N, n = Lambda_inv.shape[:2]
    trace_M = (M.reshape(N, 36) @ stack.eye6_flat).tolist()           # traces as dot products with vec(I):
    trace_L = (Lambda_inv.reshape(N, n * n) @ stack.eye_n_flat).tolist()   # cheaper than ndarray.trace here
    return all(0.0 < m * lam * tol2 < 1.0 for m, lam, tol2 in zip(trace_M, trace_L, stack.singular_tol2))
