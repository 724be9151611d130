"""SE(2) kinematics of chapter 4: the +90 degree operator s(.) (4.31), R(phi) (4.32), unit
vectors u = (cos phi, sin phi) (4.72)-(4.73) and the planar rigid-body constraint A (4.47).

Conventions: a planar twist is ``[v_x, v_y, omega]`` (linear first), a planar wrench
``[f_x, f_y, torque]``. ``R(phi_1j)`` maps coordinates in frame {j} into frame {1}
(``^1 v = R(phi_1j) ^j v``), ``phi_1j`` being the orientation of {j} relative to {1}.
"""

from __future__ import annotations

import numpy as np

S90 = np.array([[0.0, -1.0], [1.0, 0.0]])


def s_op(r) -> np.ndarray:
    """``s(r)`` of (4.31): r rotated by +90 degrees, shape (..., 2); ``omega * s(r)`` is the
    velocity of a point at ``r`` on a body turning at ``omega``."""
    r = np.asarray(r, dtype=float)
    out = np.empty_like(r)
    out[..., 0], out[..., 1] = -r[..., 1], r[..., 0]
    return out


def rot2(phi) -> np.ndarray:
    """Rotation matrix R(phi) of (4.32), shape (..., 2, 2)."""
    phi = np.asarray(phi, dtype=float)
    c, s = np.cos(phi), np.sin(phi)
    R = np.empty(phi.shape + (2, 2))
    R[..., 0, 0], R[..., 0, 1], R[..., 1, 0], R[..., 1, 1] = c, -s, s, c
    return R


def unit_vector(phi) -> np.ndarray:
    """``u = (cos phi, sin phi)`` of (4.72), shape (..., 2); ``R(phi) = [u, s(u)]`` (4.73)."""
    return np.stack([np.cos(phi), np.sin(phi)], axis=-1)


def force_matrix(f) -> np.ndarray:
    """``[f, s(f)]`` of (4.76), shape (..., 2, 2): ``R(phi) f == [f, s(f)] u(phi)``."""
    f = np.asarray(f, dtype=float)
    M = np.empty(f.shape + (2,))
    M[..., 0], M[..., 1] = f, s_op(f)
    return M


def constraint_matrix(r) -> np.ndarray:
    """Planar rigid-body velocity constraint A of (4.47), shape (3(N-1), 3N), ``A xdot = 0``.

    Block row j-1 (j = 2..N) reads ``pdot_1 - omega_1 s(r_1) - pdot_j + omega_j s(r_j)`` and
    ``omega_1 - omega_j``: end effectors 1 and j move as one rigid body.

    Parameters
    ----------
    r : ndarray, shape (N, 2)
        Positions of the end-effector origins relative to any common origin, in the axes the
        twists are expressed in. The row space of A (hence (4.48)) does not depend on the
        origin, so (4.49) only fixes a convention.
    """
    r = np.asarray(r, dtype=float)
    N = len(r)
    A = np.zeros((3 * (N - 1), 3 * N))
    sr = s_op(r)
    for row, j in enumerate(range(1, N)):
        blk = A[3 * row:3 * row + 3]
        blk[0, 0] = blk[1, 1] = blk[2, 2] = 1.0
        blk[:2, 2] = -sr[0]
        blk[0, 3 * j] = blk[1, 3 * j + 1] = blk[2, 3 * j + 2] = -1.0
        blk[:2, 3 * j + 2] = sr[j]
    return A


def twist_transform(theta) -> np.ndarray:
    """``T(theta) = diag(R(theta), 1)``, shape (..., 3, 3): a planar twist or wrench from a frame
    rotated by ``theta`` into the reference axes."""
    theta = np.asarray(theta, dtype=float)
    T = np.zeros(theta.shape + (3, 3))
    T[..., :2, :2], T[..., 2, 2] = rot2(theta), 1.0
    return T


def block_diag(blocks) -> np.ndarray:
    """Block-diagonal matrix of equally shaped blocks, shape (K m, K n) for blocks (K, m, n)."""
    blocks = np.asarray(blocks, dtype=float)
    K, m, n = blocks.shape
    out = np.zeros((K * m, K * n))
    for k in range(K):
        out[k * m:(k + 1) * m, k * n:(k + 1) * n] = blocks[k]
    return out
