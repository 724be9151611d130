"""Grasp kinematics: grasp matrix G (2.45), object-EE constraints A', b' (2.39)-(2.41) and the
relative-kinematics constraint A, b between end effectors only ((3.7)/(3.8), omitted in the text).

All inputs are in world axes: ``r`` of shape (N, 3) holds the grasp vectors
``r_i = p_i - p_o`` (object COM to EE origin), ``omega_o`` the object's angular velocity.
Stacked accelerations are ``[p_dd_o; w_dot_o; p_dd_1; w_dot_1; ...]`` (2.38).
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from coop_pin.model.spatial import skew


def _check_r(r) -> np.ndarray:
    r = np.asarray(r, dtype=float)
    if r.ndim != 2 or r.shape[1] != 3 or r.shape[0] < 1:
        raise ValueError(f"grasp vectors r have shape {r.shape}; expected (N, 3) with N >= 1")
    return r


def grasp_blocks(r) -> np.ndarray:
    """Blocks ``G_i = [[I, 0], [S(r_i), I]]`` of the grasp matrix (2.45), shape (N, 6, 6)."""
    r = _check_r(r)
    G = np.zeros((len(r), 6, 6))
    G[:, :3, :3] = G[:, 3:, 3:] = np.eye(3)
    G[:, 3:, :3] = skew(r)
    return G


def grasp_matrix(r) -> np.ndarray:
    """Grasp matrix G of (2.45), shape (6, 6N): ``h_o = G h_bar`` (2.43) about the object COM.

    Block i is ``[[I, 0], [S(r_i), I]]``, mapping a wrench ``[f; t]`` applied at EE origin i
    to the equivalent wrench at the object COM (world axes). Built in place (no per-block
    temporaries): it sits in the 1 kHz coordination loop.
    """
    r = _check_r(r)
    N = len(r)
    G = np.zeros((6, 6 * N))
    idx = np.arange(6 * N)
    G[idx % 6, idx] = 1.0
    for i in range(N):
        G[3:, 6 * i:6 * i + 3] = pin.skew(r[i])
    return G


def _wrench_transport(r_i: np.ndarray) -> np.ndarray:
    X = np.eye(6)
    X[3:, :3] = pin.skew(r_i)
    return X


def constraint_matrix(r) -> np.ndarray:
    """A' of (2.40), shape (6N, 6(N+1)): ``A' x_dd' = b'`` for object plus N end effectors.

    Equals ``[-G^T, I_6N]``: rows of EE i read ``p_dd_i - p_dd_o + S(r_i) w_dot_o`` and
    ``w_dot_i - w_dot_o``.
    """
    r = _check_r(r)
    return np.hstack([-grasp_matrix(r).T, np.eye(6 * len(r))])


def constraint_vector(r, omega_o) -> np.ndarray:
    """b' of (2.41), shape (6N,): ``[S(w_o) S(w_o) r_i; 0]`` per end effector."""
    r = _check_r(r)
    w = np.asarray(omega_o, dtype=float)
    b = np.zeros((len(r), 6))
    b[:, :3] = np.cross(w, np.cross(w, r))
    return b.ravel()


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
    if not 0 <= j < N or N < 2:
        raise ValueError(f"reference end effector j={j} must be in [0, {N}) and N={N} >= 2")
    A = np.zeros((6 * (N - 1), 6 * N))
    for row, i in enumerate(k for k in range(N) if k != j):
        blk = A[6 * row:6 * row + 6]
        blk[:, 6 * j:6 * j + 6] = -_wrench_transport(r[i] - r[j]).T
        blk[:, 6 * i:6 * i + 6] = np.eye(6)
    return A


def relative_constraint_vector(r, omega, j: int = 0) -> np.ndarray:
    """b of the relative constraint, shape (6(N-1),): ``[S(w)S(w)(r_i - r_j); 0]`` for i != j."""
    r = _check_r(r)
    others = np.delete(r, j, axis=0) - r[j]
    return constraint_vector(others, omega)
