"""Spatial algebra helpers: skew matrix S(.), poses, quaternions (2.12) and rigid-body transport.

Conventions (docs/conventions.md):

- twists are ``[v; w]`` (linear first), wrenches ``[f; t]`` (force first);
- the thesis writes unit quaternions scalar-first ``(eta, eps)``, Pinocchio/Eigen store
  ``(x, y, z, w)``; functions here say which one they take;
- ``aMb`` is the placement of frame b in frame a (Pinocchio style).
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin


def skew(a: np.ndarray) -> np.ndarray:
    """Skew-symmetric matrix S(a) with ``S(a) @ b == np.cross(a, b)``.

    Parameters
    ----------
    a : ndarray, shape (..., 3)

    Returns
    -------
    ndarray, shape (..., 3, 3)
    """
    a = np.asarray(a, dtype=float)
    s = np.zeros(a.shape[:-1] + (3, 3))
    s[..., 0, 1], s[..., 0, 2] = -a[..., 2], a[..., 1]
    s[..., 1, 0], s[..., 1, 2] = a[..., 2], -a[..., 0]
    s[..., 2, 0], s[..., 2, 1] = -a[..., 1], a[..., 0]
    return s


def cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """``a x b`` for a of shape (3,) and b of shape (3,) or (n, 3), as ``b S(a)^T``.

    Much cheaper than ``np.cross`` on single vectors (about 1 us instead of 15 us).
    """
    return np.asarray(b) @ pin.skew(np.asarray(a, dtype=float)).T


def se3_from_xyz_rpy(xyz, rpy) -> pin.SE3:
    """Placement from a translation (m) and roll-pitch-yaw angles (rad), R = Rz(y) Ry(p) Rx(r).

    This is the URDF ``<origin xyz rpy>`` convention.
    """
    return pin.SE3(pin.rpy.rpyToMatrix(np.asarray(rpy, dtype=float)), np.asarray(xyz, dtype=float))


def quat_wxyz(R: np.ndarray) -> np.ndarray:
    """Unit quaternion ``(eta, eps)`` (scalar first, thesis order) of a rotation matrix, eta >= 0."""
    x, y, z, w = pin.Quaternion(np.asarray(R, dtype=float)).coeffs()
    q = np.array([w, x, y, z])
    return q if w >= 0.0 else -q


def quat_rate_matrix(q_wxyz: np.ndarray) -> np.ndarray:
    """The matrix E(q) printed in (2.12): left multiplication by q, ``E(q) p == q * p``.

    As printed, (2.12) reads ``(0, w) = E(q) dq/dt``. Differentiating a unit quaternion
    gives instead ``dq/dt = 1/2 E(q) (0, w_body)``, i.e. ``(0, w_body) = 2 E(q)^T dq/dt``
    (E is orthogonal): the printed form lacks the factor 2 and the transpose, and its
    angular velocity is in body axes (docs/errata.md). Use
    :func:`quat_rate` / :func:`angular_velocity_from_quat_rate` for the checked relations.

    Parameters
    ----------
    q_wxyz : ndarray, shape (4,)
        Unit quaternion ``(eta, eps)``, scalar first.

    Returns
    -------
    ndarray, shape (4, 4)
    """
    eta, eps = q_wxyz[0], np.asarray(q_wxyz[1:])
    E = np.empty((4, 4))
    E[0, 0], E[0, 1:] = eta, -eps
    E[1:, 0], E[1:, 1:] = eps, eta * np.eye(3) + skew(eps)
    return E


def quat_rate(q_wxyz: np.ndarray, w_world: np.ndarray) -> np.ndarray:
    """Rate of a unit quaternion ``(eta, eps)`` for world-axes angular velocity w, (2.12).

    ``dq/dt = 1/2 E(q) (0, R^T w)``, shape (4,).
    """
    R = pin.Quaternion(q_wxyz[0], *q_wxyz[1:]).toRotationMatrix()
    return 0.5 * quat_rate_matrix(q_wxyz) @ np.concatenate([[0.0], R.T @ w_world])


def angular_velocity_from_quat_rate(q_wxyz: np.ndarray, dq_wxyz: np.ndarray) -> np.ndarray:
    """World-axes angular velocity from a unit quaternion and its rate, inverse of :func:`quat_rate`.

    ``w = R(q) (2 E(q)^T dq)[1:]``, shape (3,).
    """
    R = pin.Quaternion(q_wxyz[0], *q_wxyz[1:]).toRotationMatrix()
    return R @ (2.0 * quat_rate_matrix(q_wxyz).T @ np.asarray(dq_wxyz))[1:]


def dexp3_inverse(theta: np.ndarray, w_world: np.ndarray) -> np.ndarray:
    """Rate of the exponential coordinates theta of ``R = exp(S(theta)) R_0`` for the world-axes
    angular velocity w: ``theta_dot = dexp_theta^-1 w``, shape (3,), rad/s.

    ``dexp^-1`` of the left (world-axes) trivialization is the inverse left Jacobian of SO(3),
    ``I - S(theta)/2 + (1/|theta|^2 - (1 + cos|theta|) / (2 |theta| sin|theta|)) S(theta)^2``
    (Iserles, Munthe-Kaas, Norsett & Zanna, *Lie-group methods*, Acta Numerica 2000, sec. 2.3);
    it is the transpose of the inverse right Jacobian, Pinocchio's ``Jlog3(exp3(theta))``.

    Parameters
    ----------
    theta : ndarray, shape (3,)
        Exponential coordinates, world axes, rad, |theta| < pi.
    w_world : ndarray, shape (3,)
        Angular velocity, world axes, rad/s.
    """
    return pin.Jlog3(pin.exp3(theta)).T.dot(w_world)


def transport_twist(twist_a: np.ndarray, r_ab: np.ndarray) -> np.ndarray:
    """Twist of a rigid body at point b from its twist at point a, world axes (2.31).

    ``v_b = v_a + w x r_ab`` with ``r_ab = p_b - p_a``.

    Parameters
    ----------
    twist_a : ndarray, shape (6,)  ``[v_a; w]``
    r_ab : ndarray, shape (3,)

    Returns
    -------
    ndarray, shape (6,)
    """
    v, w = twist_a[:3], twist_a[3:]
    return np.concatenate([v + np.cross(w, r_ab), w])
