"""Load distributions free of internal wrenches: G_M^+ of Theorem 3 (3.17)-(3.20) and the
Moore-Penrose inverse of Corollary 1 (3.25).

Wrenches here act on the object (``h_bar = G^+ h_o^d``, (3.16)); world axes; ``r`` (N, 3)
holds ``r_i = p_i - p_o`` from the frame origin in which ``h_o^d`` is given (the object COM
unless the origin was moved with :func:`weighted_centre`).

As printed, (3.17) and (3.25) put the torque-to-force block as ``J^-1 S(r_i)^T``; the proof's
(3.22) with (2.32) gives ``S(r_i)^T J^-1``, which is what is implemented (docs/errata.md).
"""

from __future__ import annotations

import numpy as np
from scipy.optimize import minimize

from coop_pin.model import checks as check
from coop_pin.model.errors import InputError
from coop_pin.model.grasp import grasp_blocks
from coop_pin.model.spatial import skew

BALANCE_TOL = 1e-9


def weighted_centre(r, m_star) -> np.ndarray:
    """Origin ``c = sum m*_i r_i / sum m*_i`` about which (3.20) holds, shape (3,), m.

    Grasp vectors about c are ``r - c``; a wrench ``[f; t]`` about the old origin is
    ``[f; t - S(c) f]`` about c.
    """
    r = check.grasp_vectors(r)
    m = check.positive("m_star", m_star, len(r))
    return m @ r / m.sum()


def balancing_weights(r, m_desired=None, m_min: float = 1e-3) -> np.ndarray:
    """Weights closest to ``m_desired`` (least squares) that satisfy (3.20), shape (N,).

    Solves ``min |m - m_desired|^2`` s.t. ``sum_i m_i r_i = 0``, ``m_i >= m_min`` (SLSQP).
    Raises :class:`~coop_pin.model.errors.InputError` (``name == "r"``) when no such weights
    exist (origin outside the grasp points' hull).
    """
    r = check.grasp_vectors(r)
    N = len(r)
    m_d = np.ones(N) if m_desired is None else check.positive("m_desired", m_desired, N)
    m = _project_balanced(r, m_d)  # the unconstrained least-squares solution
    if np.any(m < m_min):
        scale = max(np.abs(r).max(), 1e-12) * m_d.sum()
        res = minimize(lambda x: np.sum((x - m_d) ** 2), np.maximum(m, m_min),
                       jac=lambda x: 2 * (x - m_d), bounds=[(m_min, None)] * N, method="SLSQP",
                       constraints=[{"type": "eq", "fun": lambda x: x @ r / scale,
                                     "jac": lambda x: r.T / scale}],
                       options={"ftol": 1e-15, "maxiter": 500})
        m = _project_balanced(r, res.x)
    if np.any(m < m_min * (1 - 1e-6)):
        raise InputError("r", r, f"grasp vectors from an origin inside the convex hull of the grasp points, "
                         f"so that weights m*_i >= {m_min} satisfy (3.20)")
    return m


def _project_balanced(r: np.ndarray, m: np.ndarray) -> np.ndarray:
    """Orthogonal projection of weights m onto {m : r^T m = 0} (columns of r below 1e-12 m dropped)."""
    U, s, _ = np.linalg.svd(r, full_matrices=False)
    U = U[:, s > 1e-12]
    return m - U @ (U.T @ m)


def load_distribution(r, m_star, J_star, tol: float = BALANCE_TOL) -> np.ndarray:
    """Load distribution G_M^+ of Theorem 3, eq. (3.17), shape (6N, 6).

    Block i maps ``h_o^d = [f; t]`` to the wrench on the object at grasp i:
    ``f_i = m*_i/m*_o f + m*_i S(r_i)^T J*_o^-1 t`` and ``t_i = J*_i J*_o^-1 t``, with
    ``m*_o = sum m*_i`` (3.18) and ``J*_o = sum J*_i + sum m*_i S(r_i) S(r_i)^T`` (3.19).
    It equals the weighted pseudo-inverse ``W G^T (G W G^T)^-1``, W = diag(m*_i I, J*_i).

    Parameters
    ----------
    r : ndarray, shape (N, 3)
        Grasp vectors, world axes, m; must satisfy (3.20) ``sum m*_i r_i = 0``.
    m_star : ndarray, shape (N,)
        Positive virtual masses, kg.
    J_star : ndarray, shape (N, 3, 3)
        Symmetric positive-definite virtual inertias, world axes, kg m^2.
    tol : float
        Allowed ``|sum m*_i r_i|`` relative to ``max|r| sum m*_i``.

    Raises
    ------
    InputError
        Bad shapes, non-positive weights, or a violated (3.20) (``name == "r"``, ``value`` the
        grasp vectors; ``expected`` names :func:`weighted_centre`).
    """
    r = check.grasp_vectors(r)
    N = len(r)
    m = check.positive("m_star", m_star, N)
    J = check.spd("J_star", J_star, N, 3)
    err, thr = np.linalg.norm(m @ r), tol * max(np.abs(r).max(), 1.0) * m.sum()
    if err > thr:
        raise InputError("r", r, f"grasp vectors satisfying (3.20), |sum_i m*_i r_i| <= {thr:.1e} kg m (here "
                         f"{err:.3e}): about weighted_centre(r, m_star) = {weighted_centre(r, m)}, or weights "
                         f"from balancing_weights(r)")
    S = skew(r)
    J_o_inv = np.linalg.inv(J.sum(0) + np.einsum("i,iab,icb->ac", m, S, S))
    Gp = np.zeros((N, 6, 6))
    Gp[:, :3, :3] = (m / m.sum())[:, None, None] * np.eye(3)
    Gp[:, :3, 3:] = m[:, None, None] * np.transpose(S, (0, 2, 1)) @ J_o_inv
    Gp[:, 3:, 3:] = J @ J_o_inv
    return Gp.reshape(6 * N, 6)


def moore_penrose(r) -> np.ndarray:
    """Moore-Penrose inverse of G by Corollary 1, eq. (3.25), shape (6N, 6).

    (3.25) with ``J_bar = I + 1/N sum S(r_i) S(r_i)^T`` holds for grasps centred at the
    origin, ``sum r_i = 0`` ((3.20) with unit weights, which (3.27) assumes). For any other
    ``r`` it is applied about the centroid c and composed with the wrench transport to c:
    ``pinv(G(r)) = G_c^+ [[I, 0], [-S(c), I]]`` (both are the right inverse of G with range
    Im(G^T)).
    """
    r = check.grasp_vectors(r)
    c = r.mean(0)
    N = len(r)
    Gp = load_distribution(r - c, np.ones(N), np.tile(np.eye(3), (N, 1, 1)), tol=1e-9)
    return Gp @ grasp_blocks(-c[None])[0]                    # [[I, 0], [-S(c), I]]: wrench about c
