"""Grasp kinematics: grasp matrix G (2.45), object-EE constraints A', b' (2.39)-(2.41) and the
relative-kinematics constraint A, b between end effectors only ((3.7)/(3.8), omitted in the text).

All inputs are in world axes: ``r`` of shape (N, 3) holds the grasp vectors
``r_i = p_i - p_o`` (object COM to EE origin), ``omega_o`` the object's angular velocity.
Stacked accelerations are ``[p_dd_o; w_dot_o; p_dd_1; w_dot_1; ...]`` (2.38).
"""

from __future__ import annotations

import numpy as np

from coop_pin.model.errors import InputError
from coop_pin.model.spatial import skew


def _skew_block_map() -> np.ndarray:
    """P, shape (3, 36): ``r @ P`` is vec (row-major) of the 6x6 matrix with S(r) in its (2,1) block."""
    P = np.zeros((3, 36))
    for row, col, k, sign in ((3, 1, 2, -1), (3, 2, 1, 1), (4, 0, 2, 1), (4, 2, 0, -1), (5, 0, 1, -1), (5, 1, 0, 1)):
        P[k, 6 * row + col] = sign
    P.setflags(write=False)
    return P


_S_MAP = _skew_block_map()
_EYE6_FLAT = np.eye(6).ravel()
_EYE6_FLAT.setflags(write=False)


def _check_r(r) -> np.ndarray:
    r = np.asarray(r, dtype=float)
    if r.ndim != 2 or r.shape[1] != 3 or r.shape[0] < 1:
        raise InputError("r", r, "grasp vectors of shape (N, 3) with N >= 1, m")
    return r


def grasp_blocks(r, checked: bool = True) -> np.ndarray:
    """Blocks ``G_i = [[I, 0], [S(r_i), I]]`` of the grasp matrix (2.45), shape (N, 6, 6).

    The one construction of G in coop_pin: ``vec(G_i) = vec(I_6) + r_i P`` with the constant
    linear map P of ``r -> S(r)`` (exact: P holds only 0 and +-1). ``G_i`` maps a wrench
    ``[f; t]`` at EE origin i to the same wrench about the object COM, world axes; ``G_i^T``
    maps the object twist to the EE twist (2.31). It equals Pinocchio's
    ``pin.SE3(I, r_i).toDualActionMatrix()``.

    Parameters
    ----------
    r : ndarray, shape (N, 3)
        Grasp vectors ``r_i = p_i - p_o``, world axes, m (2.30).
    checked : bool
        ``False`` skips the shape check, for hot paths whose ``r`` is a float (N, 3) array
        they built themselves.
    """
    r = _check_r(r) if checked else r
    return (r @ _S_MAP + _EYE6_FLAT).reshape(len(r), 6, 6)


def grasp_matrix(r) -> np.ndarray:
    """Grasp matrix G of (2.45), shape (6, 6N): ``h_o = G h_bar`` (2.43) about the object COM.

    The blocks of :func:`grasp_blocks` side by side.
    """
    G = grasp_blocks(r)
    return G.transpose(1, 0, 2).reshape(6, 6 * len(G))


def grasp_pinv(G) -> np.ndarray:
    """Moore-Penrose inverse of a grasp matrix, ``G^+ = G^T (G G^T)^-1`` (3.28)-(3.29), shape (6N, 6).

    The one numerical form of G^+ in coop_pin (the load distribution (3.16) of the coordinator,
    the classical internal wrenches (3.15)); :func:`coop_pin.analysis.moore_penrose` is the
    thesis' closed form (3.25) of the same matrix. ``G G^T`` is positive definite for every
    grasp (each block of G holds I_6).

    Parameters
    ----------
    G : ndarray, shape (6, 6N)
        Grasp matrix (2.45) (:func:`grasp_matrix`), world or object axes.
    """
    G = np.asarray(G, dtype=float)
    return np.linalg.solve(G @ G.T, G).T


def kernel_part(G, h, G_plus=None) -> np.ndarray:
    """The Ker(G) part ``(I - G^+ G) h`` of stacked EE wrenches, eq. (3.15), shape (6N,).

    Parameters
    ----------
    G : ndarray, shape (6, 6N)
        Grasp matrix (2.45).
    h : ndarray, shape (6N,)
        Stacked wrenches ``[f_1; t_1; ...]`` at the EE origins, same axes as G, N and N m.
    G_plus : ndarray, shape (6N, 6), optional
        A right inverse of G; Moore-Penrose (:func:`grasp_pinv`) if None.
    """
    G_plus = grasp_pinv(G) if G_plus is None else G_plus
    return h - G_plus @ (G @ h)


def grasp_twists(r, twist_o) -> np.ndarray:
    """EE twists of a rigid grasp, ``G_i^T xdot_o = [p_dot_o + w_o x r_i; w_o]`` (2.31), shape (N, 6).

    ``twist_o`` : ndarray, shape (6,), the object twist ``[p_dot_o; w_o]`` at its COM, world axes.
    """
    return np.asarray(twist_o, dtype=float) @ grasp_blocks(r)


def grasp_congruence(Gb, X, GX=None) -> np.ndarray:
    """``sum_i G_i X_i G_i^T``, shape (6, 6): EE inertias, dampings or stiffnesses seen at the COM.

    The object-level inertia of the Gauss solve (2.47) is ``M_o`` plus this sum of the EE
    inertias, Theorem 5's M, D, K (3.36)-(3.39) are such sums.

    Parameters
    ----------
    Gb : ndarray, shape (N, 6, 6)   blocks G_i (:func:`grasp_blocks`)
    X : ndarray, shape (N, 6, 6)    EE quantities in world axes at the EE origins
    GX : ndarray, shape (N, 6, 6), optional
        ``Gb @ X`` if the caller has it already (the Gauss solve reuses it for its right side).
    """
    GX = Gb @ X if GX is None else GX
    return np.add.reduce(GX @ Gb.mT, axis=0)                # = (...).sum(axis=0), without its wrapper


def grasp_blocks_and_bias(r, Sw):
    """Blocks ``G_i`` (2.45), shape (N, 6, 6), and ``b_i = [S(w) S(w) r_i; 0]`` (2.41), shape (N, 6),
    for a float (N, 3) array ``r`` (not checked) and ``Sw = S(w_o)``: the Gauss path's pair.

    ``S(w)^2`` is symmetric, so the rows ``r_i^T S(w)^2`` are ``(S(w)^2 r_i)^T``. Both arrays
    are new (nothing is cached between calls); ``b`` may be updated in place.
    """
    b = np.zeros((len(r), 6))
    np.matmul(r, Sw @ Sw, out=b[:, :3])
    return grasp_blocks(r, checked=False), b


def constraint_matrix(r) -> np.ndarray:
    """A' of (2.40), shape (6N, 6(N+1)): ``A' x_dd' = b'`` for object plus N end effectors.

    Equals ``[-G^T, I_6N]``: rows of EE i read ``p_dd_i - p_dd_o + S(r_i) w_dot_o`` and
    ``w_dot_i - w_dot_o``.
    """
    r = _check_r(r)
    return np.hstack([-grasp_matrix(r).T, np.eye(6 * len(r))])


def constraint_vector(r, omega_o) -> np.ndarray:
    """b' of (2.41), shape (6N,): ``[S(w_o) S(w_o) r_i; 0]`` per end effector."""
    return grasp_blocks_and_bias(_check_r(r), skew(np.asarray(omega_o, dtype=float)))[1].ravel()


def relative_constraint_matrix(r, j: int = 0) -> np.ndarray:
    """Relative-kinematics constraint A between end effectors only, shape (6(N-1), 6N).

    The thesis omits (3.7); this is what (3.4), Fig. 3.1 and (3.13) imply: for every
    ``i != j`` the rigid body through EE j and EE i gives
    ``p_dd_i - p_dd_j + S(r_i - r_j) w_dot_j = S(w)S(w)(r_i - r_j)`` and ``w_dot_i - w_dot_j = 0``.
    It is (2.40) with the object replaced by end effector j, and ``G A^T = 0`` (3.13).

    Parameters
    ----------
    r : ndarray, shape (N, 3)
    j : int
        Reference end effector (0-based; the thesis' j = 1 is ``j=0``).
    """
    r = _check_r(r)
    N = len(r)
    if N < 2:
        raise InputError("r", r, "grasp vectors of at least two end effectors, shape (N, 3) with N >= 2")
    if not 0 <= j < N:
        raise InputError("j", j, f"a reference end effector in [0, {N})")
    G_rel = grasp_blocks(r - r[j])                          # G(r_i - r_j): EE j's twist to EE i's
    A = np.zeros((6 * (N - 1), 6 * N))
    for row, i in enumerate(k for k in range(N) if k != j):
        blk = A[6 * row:6 * row + 6]
        blk[:, 6 * j:6 * j + 6] = -G_rel[i].T
        blk[:, 6 * i:6 * i + 6] = np.eye(6)
    return A


def relative_constraint_vector(r, omega, j: int = 0) -> np.ndarray:
    """b of the relative constraint, shape (6(N-1),): ``[S(w)S(w)(r_i - r_j); 0]`` for i != j."""
    r = _check_r(r)
    others = np.delete(r, j, axis=0) - r[j]
    return constraint_vector(others, omega)
