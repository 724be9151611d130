"""Theorem 7: ultimate bound of the object pose error from bounded disturbances h_tilde_i.

The linearized interaction dynamics (3.83) ``M dxdd + D dxd + K dx = h_Sigma`` with
``h_Sigma = G h_tilde + h_tilde_o`` (proof of Theorem 7) is exponentially stable, so for
``||f_Sigma|| <= F`` and ``||t_Sigma|| <= T`` the pose error ends within

    ||dp|| <= g_pf F + g_pt T,     ||dtheta|| <= g_rf F + g_rt T,

with the peak-to-peak gains ``g = int_0^inf ||C e^{A t} B|| dt`` of the blocks (position /
rotation rows, force / torque columns). (A sup-norm bound through the L1 norm of the impulse
response: ``||y(t)|| <= int ||C e^{A s} B|| ||h(t - s)|| ds``.)

M, D, K are built here from Theorem 5's energy argument because ``coop_pin.analysis`` was not
on main when this was written: the kinetic energy of the object plus the end-effector
inertias ``M_i`` rigidly attached at the grasps gives ``M = M_o + sum G_i M_i G_i^T``
(``G_i = [[I, 0], [S(r_i), I]]``, (2.45)), and the Hessian of the spring potential (3.47) at
the unloaded equilibrium gives the symmetric ``K = sum G_i diag(k_i I, kappa_i I) G_i^T``,
likewise ``D``. (3.36) and (3.37) are this sum; (3.39) as printed is not (its (1,2) block is
0 and its (2,1) block ``S^T(r_i) k_i``; the Hessian has ``k_i S^T(r_i)`` and ``k_i S(r_i)``).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.linalg import expm

from ..grasp import grasp_matrix


@dataclass(frozen=True)
class Impedance:
    """Per-EE impedance gains (the same for every arm): N/m, N s/m, N m/rad, N m s/rad."""

    k: float
    d: float
    kappa: float
    delta: float


#: gains of the experiment of thesis section 3.4.1 (k_i, d_i, kappa_i, delta_i)
EXPERIMENT_3_4_1 = Impedance(k=300.0, d=180.0, kappa=50.0, delta=10.0)


@dataclass(frozen=True)
class LinearizedObject:
    """``M dxdd + D dxd + K dx = h`` (3.83), world axes about the object COM, shapes (6, 6)."""

    M: np.ndarray
    D: np.ndarray
    K: np.ndarray

    @property
    def A(self) -> np.ndarray:
        """State matrix of ``(dx, dxd)``, shape (12, 12)."""
        Minv = np.linalg.inv(self.M)
        return np.block([[np.zeros((6, 6)), np.eye(6)], [-Minv @ self.K, -Minv @ self.D]])


def linearized_object(r, M_o: np.ndarray, ee_inertias, impedance: Impedance) -> LinearizedObject:
    """M, D, K of (3.83) from grasp vectors ``r`` (N, 3), object inertia ``M_o`` (6, 6, world
    axes at the COM) and end-effector inertias ``ee_inertias`` (N, 6, 6) at the grasps."""
    r = np.asarray(r, dtype=float)
    blocks = [grasp_matrix(ri[None]) for ri in r]
    diag = lambda a, b: np.diag([a] * 3 + [b] * 3)  # noqa: E731
    M = M_o + sum(G @ Mi @ G.T for G, Mi in zip(blocks, ee_inertias))
    D = sum(G @ diag(impedance.d, impedance.delta) @ G.T for G in blocks)
    K = sum(G @ diag(impedance.k, impedance.kappa) @ G.T for G in blocks)
    return LinearizedObject(M, D, K)


@dataclass(frozen=True)
class PeakGains:
    """``int ||C e^{At} B|| dt`` per block: rows (position m, rotation rad), columns
    (force N, torque N m), shape (2, 2); ``horizon`` s integrated, ``tail`` the neglected rest
    (relative, from the decay of the last sample)."""

    gains: np.ndarray
    horizon: float
    tail: float


def peak_gains(lin: LinearizedObject, max_samples: int = 100_000) -> PeakGains:
    """Peak-to-peak gains of (3.83) by trapezoidal integration of ``||C e^{At} B||`` over
    ``30 / decay`` s with a step of ``0.04 / max|eig(A)|`` (relative error ~1e-4)."""
    A = lin.A
    eig = np.linalg.eigvals(A)
    decay = -np.max(eig.real)
    if not decay > 0:
        raise ValueError(f"(3.83) is not exponentially stable: max Re eig(A) = {-decay:.3e}")
    horizon = 30.0 / decay
    n = int(min(max_samples, max(2000, horizon * np.abs(eig).max() / 0.04)))
    dt = horizon / n
    step = expm(A * dt)
    X = np.empty((n + 1, 12, 6))
    X[0] = np.vstack([np.zeros((6, 6)), np.linalg.inv(lin.M)])  # e^{At} B, B = [0; M^-1]
    for k in range(n):
        X[k + 1] = step @ X[k]
    blocks = [(slice(0, 3), slice(0, 3)), (slice(0, 3), slice(3, 6)), (slice(3, 6), slice(0, 3)),
              (slice(3, 6), slice(3, 6))]
    norms = np.stack([np.linalg.svd(X[:, rows, cols], compute_uv=False)[:, 0] for rows, cols in blocks], axis=1)
    gains = (dt * (norms.sum(0) - 0.5 * (norms[0] + norms[-1]))).reshape(2, 2)
    return PeakGains(gains, horizon, float(norms[-1].max() / max(norms.max(), 1e-300)))


@dataclass(frozen=True)
class ObjectBound:
    """Theorem 7's ultimate bound: ``||dp|| <= position`` m, ``||dtheta|| <= rotation`` rad,
    for net disturbance bounds ``force`` N and ``torque`` N m."""

    position: float
    rotation: float
    force: float
    torque: float


def net_disturbance(r, force_bounds, torque_bounds, object_force: float = 0.0,
                    object_torque: float = 0.0) -> tuple[float, float]:
    """Bounds of ``h_Sigma = G h_tilde + h_tilde_o``: ``F = sum ||f_i|| + ||f_o||``,
    ``T = sum (||t_i|| + ||r_i|| ||f_i||) + ||t_o||`` (N, N m)."""
    r, f, t = np.asarray(r, float), np.asarray(force_bounds, float), np.asarray(torque_bounds, float)
    return (float(f.sum() + object_force),
            float(np.sum(t + np.linalg.norm(r, axis=1) * f) + object_torque))


def object_bound(lin: LinearizedObject, force: float, torque: float) -> ObjectBound:
    """Ultimate bound of (3.83) for ``||f_Sigma|| <= force``, ``||t_Sigma|| <= torque``."""
    g = peak_gains(lin).gains
    return ObjectBound(float(g[0, 0] * force + g[0, 1] * torque), float(g[1, 0] * force + g[1, 1] * torque),
                       force, torque)
