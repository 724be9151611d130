"""Internal wrenches: Definition 1 by the constraining wrenches of the end effectors alone
((3.10), Lemma 1), and the classical null-space decomposition (3.15) for comparison.

Conventions (docs/conventions.md): world axes; EE wrenches ``h_i = [f_i; t_i]`` act on end effector i
at its frame origin; stacked EE accelerations are ``[p_dd_1; w_dot_1; ...; p_dd_N; w_dot_N]``
(classical accelerations of the EE origins); ``r`` (N, 3) holds ``r_i = p_i - p_o``.
"""

from __future__ import annotations

import numpy as np
from scipy.linalg import block_diag, cho_factor, cho_solve

from coop_pin.model import checks as check
from coop_pin.model.errors import InputError
from coop_pin.model.grasp import (
    grasp_matrix,
    grasp_pinv,
    kernel_part,
    relative_constraint_matrix,
    relative_constraint_vector,
)

RIGHT_INVERSE_TOL = 1e-9


def internal_wrenches(r, M, xdd_cmd, omega, j: int = 0) -> np.ndarray:
    """Internal wrenches ``h_int = A^T (A M^-1 A^T)^-1 (b - A xdd_cmd)``, eq. (3.10).

    They are the constraining wrenches of the end effectors *without* the object (Fig. 3.1):
    the wrenches that make the commanded accelerations (3.5) compatible with the relative
    kinematics ``A xdd = b`` between the end effectors ((3.7)/(3.8), see
    :func:`coop_pin.model.grasp.relative_constraint_matrix`). They lie in Ker(G) (Theorem 2) and do
    not depend on the reference end effector ``j``.

    Parameters
    ----------
    r : ndarray, shape (N, 3)
        Grasp vectors, world axes, m (N >= 2).
    M : ndarray, shape (N, 6, 6)
        Symmetric positive-definite EE (virtual) inertias M_i (2.13), world axes.
    xdd_cmd : ndarray, shape (6N,)
        Commanded EE accelerations ``xdd^x`` (3.5), m/s^2 and rad/s^2.
    omega : ndarray, shape (3,)
        The common angular velocity of the end effectors, rad/s.
    j : int
        Reference end effector of A (0-based).

    Returns
    -------
    ndarray, shape (6N,)
        ``[f_1; t_1; ...]``, N and N m, acting on the end effectors.
    """
    r = check.grasp_vectors(r)
    N = len(r)
    Minv = block_diag(*np.linalg.inv(check.spd("M", M, N, 6)))
    xdd = check.array("xdd_cmd", xdd_cmd, (6 * N,))
    w = check.array("omega", omega, (3,))
    A = relative_constraint_matrix(r, j)
    b = relative_constraint_vector(r, w, j)
    lam = cho_solve(cho_factor(A @ Minv @ A.T), b - A @ xdd)
    return A.T @ lam


def classical_internal_wrenches(r, h, G_plus=None) -> np.ndarray:
    """Classical internal components ``(I - G^+ G) h`` of stacked EE wrenches, eq. (3.15).

    The result depends on the chosen generalized inverse ``G^+`` (default: the Moore-Penrose
    inverse, as in [51, 53]); Section 3.1.3 argues that it presumes a load distribution.

    Parameters
    ----------
    r : ndarray, shape (N, 3)
    h : ndarray, shape (6N,)
    G_plus : ndarray, shape (6N, 6), optional
        Any right inverse of G; Moore-Penrose (:func:`coop_pin.model.grasp.grasp_pinv`) if None
        (``G G_plus = I`` within :data:`RIGHT_INVERSE_TOL`, else
        :class:`~coop_pin.model.errors.InputError` with ``name == "G_plus"``).

    Returns
    -------
    ndarray, shape (6N,)
    """
    r = check.grasp_vectors(r)
    N = len(r)
    h = check.array("h", h, (6 * N,))
    G = grasp_matrix(r)
    Gp = grasp_pinv(G) if G_plus is None else check.array("G_plus", G_plus, (6 * N, 6))
    err = np.abs(G @ Gp - np.eye(6)).max()
    if err > RIGHT_INVERSE_TOL:
        raise InputError("G_plus", Gp, f"a right inverse of G, max |G G_plus - I| <= {RIGHT_INVERSE_TOL:.0e} "
                         f"(here {err:.2e})")
    return kernel_part(G, h, Gp)
