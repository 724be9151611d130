"""Force/velocity model of cooperative manipulation in SE(2), (4.41)-(4.49).

With the velocity-tracking law (4.42) and infinite gain (4.44) every end effector moves as
``xdot_i = xdot_i^d + C_i h_i`` (4.43); stacking gives the "inertia" ``C^-1`` of (4.45), and
Gauss' principle on the velocity constraint ``A xdot = 0`` (4.46)-(4.47) gives the wrenches

    h = A^T (A C A^T)^-1 (b - A xdot^d),  b = 0    (4.48)

All quantities here are in common (world) axes; :mod:`coop_pin.estimation.planar.adaptive` rotates them
to and from the end-effector frames.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from coop_pin.estimation.planar.kinematics import block_diag, constraint_matrix


@dataclass(frozen=True)
class PlanarResponse:
    """Velocities and wrenches of the N end effectors, common axes.

    Attributes
    ----------
    xdot : ndarray, shape (N, 3)
        Actual twists ``[v_x, v_y, omega]`` (m/s, rad/s), a rigid-body motion.
    h : ndarray, shape (N, 3)
        Wrenches ``[f_x, f_y, torque]`` on each end effector (N, N m), (4.48).
    """

    xdot: np.ndarray
    h: np.ndarray


def force_velocity_response(r, compliance, xdot_desired) -> PlanarResponse:
    """Actual twists and wrenches for desired twists, Gauss' principle (4.45)-(4.48).

    Parameters
    ----------
    r : ndarray, shape (N, 2)
        End-effector positions about any common origin (m).
    compliance : ndarray, shape (N, 3, 3)
        Compliances C_i in the common axes (m/(N s), rad/(N m s)), symmetric positive definite.
    xdot_desired : ndarray, shape (N, 3)
        Desired twists ``xdot_i^d`` in the common axes.
    """
    A = constraint_matrix(r)
    C = block_diag(compliance)
    xd = np.asarray(xdot_desired, dtype=float).ravel()
    lam = np.linalg.solve(A @ C @ A.T, -A @ xd)
    h = A.T @ lam
    return PlanarResponse(xdot=(xd + C @ h).reshape(-1, 3), h=h.reshape(-1, 3))
