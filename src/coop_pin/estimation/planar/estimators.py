"""Online estimators of the planar grasp parameters ``r_1j`` (frame {1}) and ``phi_1j``.

Every estimator has a flat state vector and three methods: ``initial_state(r_hat0,
phi_hat0)``, ``derivative(state, measurement)`` and ``estimates(state) -> (r_hat, phi_hat)``.

- :class:`ThesisEstimator`: the unit-vector law (4.77)-(4.79) for the orientations and the
  gradient law (4.59)-(4.60) for the displacements, the scheme of 4.4.5. ``printed=True`` keeps
  the sign of (4.78) as printed (``W_u u_hat - ^1f_1``), which drives ``u_hat`` to ``-u``;
  ``printed=False`` corrects it to ``W_u u_hat + ^1f_1`` (the prediction error of (4.77)).
  Both read the projection (4.79) ``I - u_hat^T u_hat`` (zero on the unit circle) as
  ``I - u_hat u_hat^T``, and use the computable ``R(phi_hat_1j) ^j pdot_j`` where (4.59) prints
  the unknown ``R(phi_tilde_1j) ^j pdot_j``.
- :class:`VelocityRegressionEstimator`: a joint linear regression of ``(u_1j, r_1j)`` from
  velocities alone (the model behind Proposition 4):
  ``^1 pdot_1 = [^j pdot_j, s(^j pdot_j)] u_1j - omega s(r_1j)``, solved by any estimator of
  :mod:`coop_pin.estimation.estimators` (least squares or normalized gradient). Its excitation is
  the object motion itself, not the force error, so it does not fade as the estimates improve.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from coop_pin.estimation.estimators import gain_matrix
from coop_pin.estimation.planar.kinematics import S90, block_diag, force_matrix, rot2, s_op, unit_vector
from coop_pin.model.errors import InputError


@dataclass(frozen=True)
class PlanarMeasurement:
    """What the arms measure locally at one instant.

    Attributes
    ----------
    forces : ndarray, shape (N, 2)
        ``^i f_i``, force on EE i in its own frame, N.
    velocities : ndarray, shape (N, 2)
        ``^i pdot_i``, linear velocity of EE i in its own frame, m/s.
    omega : float
        Angular velocity (the same in every frame of the plane), rad/s.
    """

    forces: np.ndarray
    velocities: np.ndarray
    omega: float


def _phi_from_u(u: np.ndarray) -> np.ndarray:
    return np.arctan2(u[:, 1], u[:, 0])


class ThesisEstimator:
    """Orientation law (4.78)-(4.79) cascaded with the displacement law (4.59)-(4.60).

    Parameters
    ----------
    n_arms : int
    K_u, K_r : float or ndarray, shape (2(N-1), 2(N-1))
        Positive definite gains (4.89 uses 10 and 100).
    printed : bool
        Keep the sign of (4.78) as printed (see module docstring).
    """

    def __init__(self, n_arms: int, K_u, K_r, printed: bool = True):
        self.m = n_arms - 1
        self.K_u = gain_matrix(K_u, 2 * self.m, "K_u")
        self.K_r = gain_matrix(K_r, 2 * self.m, "K_r")
        self.printed = bool(printed)

    def initial_state(self, r_hat0, phi_hat0) -> np.ndarray:
        """State ``[phi_hat (N-1); r_hat (2(N-1))]``: ``u_hat = u(phi_hat)`` stays on the circle."""
        return np.concatenate([np.asarray(phi_hat0, float).ravel(), np.asarray(r_hat0, float).ravel()])

    def estimates(self, state):
        m = self.m
        return state[m:].reshape(m, 2), state[:m].copy()

    def derivative(self, state, meas: PlanarMeasurement) -> np.ndarray:
        """``[phi_hat_dot; r_hat_dot]``; ``phi_hat_dot_j = s(u_hat_j)^T u_hat_dot_j`` with
        ``u_hat_dot`` of (4.78): the law integrated on the unit circle, where (4.79) keeps it
        in continuous time (numerically the circle is not attracting)."""
        m = self.m
        r_hat, phi_hat = self.estimates(state)
        u_hat = unit_vector(phi_hat)
        f1, fj = meas.forces[0], meas.forces[1:]
        W_u = np.hstack(list(force_matrix(fj)))                       # (2, 2m), (4.77)
        e_u = W_u @ u_hat.ravel() + (-f1 if self.printed else f1)      # (4.78)
        P = block_diag(np.eye(2) - u_hat[:, :, None] * u_hat[:, None, :])  # (4.79)
        du = (-self.K_u @ P @ W_u.T @ e_u).reshape(m, 2)
        dphi = np.einsum("ja,ja->j", s_op(u_hat), du)
        return np.concatenate([dphi, displacement_rate(self.K_r, r_hat, phi_hat, meas)])


def displacement_rate(K_r, r_hat, phi_hat, meas: PlanarMeasurement) -> np.ndarray:
    """``r_hat_dot`` of (4.59)-(4.60), shape (2(N-1),), with the computable ``R(phi_hat) ^j pdot_j``."""
    v1, vj = meas.velocities[0], meas.velocities[1:]
    e_r = v1 + meas.omega * s_op(r_hat) - np.einsum("jab,jb->ja", rot2(phi_hat), vj)
    W_r = block_diag(np.broadcast_to(meas.omega * S90, (len(r_hat), 2, 2)))
    return -K_r @ W_r.T @ e_r.ravel()


class ThesisPhiEstimator:
    """Angle law (4.57)-(4.58) exactly as printed, cascaded with (4.59)-(4.60).

    ``phi_hat_dot = -K_phi W_phi^T (-sum_j R(phi_hat_1j) ^j f_j - ^1 f_1)`` with
    ``W_phi = [s(^2 f_2), ..., s(^N f_N)]``. For one biased arm this is exactly
    ``phi_hat_dot_j = K_phi |f_j|^2 (sin phi_hat_1j - sin phi_1j)``, to first order
    ``K_phi |f_j|^2 cos(phi_1j) phi_tilde_j``: it converges only where ``cos(phi_1j) < 0``,
    only from one side at ``phi_1j = +-pi/2`` and it diverges for ``|phi_1j| < pi/2`` (the
    printed regressor is the linearization at ``phi = 0``, with a sign error; docs/errata.md).

    Parameters
    ----------
    n_arms : int
    K_phi : float or ndarray, shape (N-1, N-1)
    K_r : float or ndarray, shape (2(N-1), 2(N-1))
    """

    def __init__(self, n_arms: int, K_phi, K_r):
        self.m = n_arms - 1
        self.K_phi = gain_matrix(K_phi, self.m, "K_phi")
        self.K_r = gain_matrix(K_r, 2 * self.m, "K_r")

    def initial_state(self, r_hat0, phi_hat0) -> np.ndarray:
        return np.concatenate([np.asarray(phi_hat0, float).ravel(), np.asarray(r_hat0, float).ravel()])

    def estimates(self, state):
        return state[self.m:].reshape(self.m, 2), state[:self.m].copy()

    def derivative(self, state, meas: PlanarMeasurement) -> np.ndarray:
        r_hat, phi_hat = self.estimates(state)
        f1, fj = meas.forces[0], meas.forces[1:]
        e = -np.einsum("jab,jb->a", rot2(phi_hat), fj) - f1        # (4.57)
        W_phi = s_op(fj).T                                            # (4.58), (2, N-1)
        dphi = -self.K_phi @ W_phi.T @ e
        return np.concatenate([dphi, displacement_rate(self.K_r, r_hat, phi_hat, meas)])


def velocity_regressor(meas: PlanarMeasurement):
    """Joint regressor of ``theta = (u_12, r_12, ..., u_1N, r_1N)``, shape (2(N-1), 4(N-1)),
    and measurement ``y = (^1 pdot_1, ..., ^1 pdot_1)``, shape (2(N-1),).

    Row block j: ``^1 pdot_1 = [^j pdot_j, s(^j pdot_j)] u_1j - omega S90 r_1j`` (rigid-body
    velocity (2.31) of EE j expressed in {1} with ``R(phi_1j) = [u, s(u)]`` (4.73)).
    """
    vj = meas.velocities[1:]
    blocks = [np.hstack([force_matrix(v), -meas.omega * S90]) for v in vj]
    return block_diag(blocks), np.tile(meas.velocities[0], len(vj))


class VelocityRegressionEstimator:
    """``(u_1j, r_1j)`` from velocities by an Appendix A estimator; ``phi_hat = atan2(u_hat)``.

    Parameters
    ----------
    base : GradientEstimator or LeastSquaresEstimator
        With ``n_params == 4 (N - 1)``.
    """

    def __init__(self, n_arms: int, base):
        self.m = n_arms - 1
        if base.n_params != 4 * self.m:
            raise InputError("base", base, f"an Appendix A estimator with n_params = 4 (N - 1) = {4 * self.m}, "
                                           f"not {base.n_params}")
        self.base = base

    def initial_state(self, r_hat0, phi_hat0) -> np.ndarray:
        theta = np.hstack([unit_vector(phi_hat0), np.asarray(r_hat0, float)]).ravel()
        return self.base.initial_state(theta)

    def estimates(self, state):
        theta = self.base.parameters(state).reshape(self.m, 4)
        return theta[:, 2:].copy(), _phi_from_u(theta[:, :2])

    def derivative(self, state, meas: PlanarMeasurement) -> np.ndarray:
        return self.base.derivative(state, *velocity_regressor(meas))
