"""Robust joint-space tracking controller of Lemma 3, eqs. (3.71)-(3.73), on top of (2.5).

With ``e = (xi_tilde, xi_tilde_dot)``, ``xi_tilde = xi^d - xi`` (thesis sign), the closed loop
of (2.4), (2.5), (3.71) is ``e_dot = H e + D (eta - w)`` with ``H = [[0, I], [-K_P, -K_D]]``,
``D = [0; I]`` and eta of (3.78). ``Q`` solves ``H^T Q + Q H = -P`` and ``u = D^T Q e`` (3.73);
``V = e^T Q e`` gives ``dV/dt = -e^T P e + 2 u^T (eta - w)``.

``design`` switches the robust term (:mod:`.designs`): "book" is (3.72); "weighted" takes the
direction of (3.72) in the estimate's metric; "torque" adds ``tau_r = rho' u / ||u||`` to the
torque. All three command ``tau = Lambda_hat mu + Gamma_hat`` with ``mu = v0 + w``.

(3.73) as printed stacks ``(xi_tilde, xi_tilde_dot, xi)`` (3n entries) against a 2n x 2n ``Q``;
the book [34, (8.79)] and this module use ``e = (xi_tilde, xi_tilde_dot)``.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
from scipy.linalg import solve_continuous_lyapunov

from coop_pin.model import checks as check
from coop_pin.model.errors import InputError
from coop_pin.robust.designs import check_design, layer_norm, sliding_term
from coop_pin.robust.uncertainty import as_estimate


@dataclass
class RobustTracker:
    """Feedback linearization (2.5) with the robust outer loop (3.71)-(3.73).

    Parameters
    ----------
    estimate : Arm or Estimate
        Source of ``Lambda_hat``, ``Gamma_hat``.
    Kp, Kd : ndarray, shape (n, n)
        Positive-definite gains of (3.71), 1/s^2 and 1/s.
    rho : float or callable
        Sliding gain: rad/s^2 (book), rad/s^2 (kg m^2)^1/2 (weighted), N m (torque); a callable
        ``rho(||e||)`` gives a state-dependent gain.
    P : ndarray, shape (2n, 2n), optional
        Positive-definite right-hand side of the Lyapunov equation (identity by default).
    epsilon : float or None
        None: discontinuous law ``w = rho u / ||u||`` (3.72); else the boundary layer
        ``w = rho u / epsilon`` inside ``||u|| < epsilon`` (the design's norm of u).
    design : {"book", "weighted", "torque"}
        The robust term, see :mod:`coop_pin.robust.designs`.
    """

    estimate: object
    Kp: np.ndarray
    Kd: np.ndarray
    rho: float | Callable[[float], float]
    P: np.ndarray | None = None
    epsilon: float | None = None
    design: str = "book"
    Q: np.ndarray = field(init=False)

    def __post_init__(self):
        self.estimate = as_estimate(self.estimate)
        check_design(self.design)
        self.Kp, self.Kd = np.atleast_2d(self.Kp), np.atleast_2d(self.Kd)
        n = self.Kp.shape[0]
        if self.epsilon is not None:
            self.epsilon = check.positive_number("epsilon", self.epsilon, "(boundary-layer width of (3.72), or None)")
        self.P = np.eye(2 * n) if self.P is None else np.asarray(self.P, dtype=float)
        self.Q = solve_continuous_lyapunov(self.H.T, -self.P)  # H^T Q + Q H = -P

    @property
    def H(self) -> np.ndarray:
        """Error-system matrix ``[[0, I], [-K_P, -K_D]]``, shape (2n, 2n)."""
        n = self.Kp.shape[0]
        return np.block([[np.zeros((n, n)), np.eye(n)], [-self.Kp, -self.Kd]])

    def gain(self, e: np.ndarray) -> float:
        """The sliding gain at error ``e`` (2n,)."""
        return float(self.rho(float(np.linalg.norm(e)))) if callable(self.rho) else float(self.rho)

    def u(self, e: np.ndarray) -> np.ndarray:
        """``u = D^T Q e`` (3.73), shape (n,)."""
        return self.Q[self.Kp.shape[0]:, :] @ e

    def robust_term(self, e: np.ndarray, q=None) -> np.ndarray:
        """The design's acceleration term ``w`` (n,) at error ``e`` (2n,); ``w = 0`` at ``u = 0``.

        "weighted" and "torque" need ``q`` (rad) for ``Lambda_hat(q)``.
        """
        Lh = None if self.design == "book" else self.estimate.inertia(np.asarray(q, dtype=float)[None])
        return sliding_term(self.design, Lh, self.u(e)[None], self.gain(e), self.epsilon)[0]

    def in_layer(self, q, e) -> bool:
        """Whether ``e`` is inside the boundary layer (the design's norm of u below epsilon)."""
        if self.epsilon is None:
            return False
        Lh = None if self.design == "book" else self.estimate.inertia(np.asarray(q, dtype=float)[None])
        return bool(layer_norm(self.design, Lh, self.u(e)[None])[0] < self.epsilon)

    def mu(self, q, v, qd, vd, ad) -> np.ndarray:
        """Outer loop (3.71): ``mu = xi_dd^d + K_D xi_tilde_dot + K_P xi_tilde + w``, rad/s^2."""
        e = np.concatenate([qd - q, vd - v])
        return ad + self.Kd @ e[len(q):] + self.Kp @ e[: len(q)] + self.robust_term(e, q)

    def torque(self, q, v, qd, vd, ad) -> np.ndarray:
        """Joint torques (2.5) ``tau = Lambda_hat mu + Gamma_hat``, N m."""
        mu = self.mu(q, v, qd, vd, ad)
        Lh = self.estimate.inertia(q[None])[0]
        return Lh @ mu + self.estimate.nonlinear(q[None], v[None])[0]

    def ultimate_bound(self, rho: float, B_M: float | None = None, d_max: float | None = None) -> float:
        """Predicted ultimate bound of ``||e||`` for the boundary-layer law with gain ``rho``.

        Inside the layer ``2 u^T (v0 - xi_dd) <= c``: ``c = rho epsilon / 2`` for "book" and
        "weighted" (their gain conditions bound ``||eta||`` in the design's norm by rho);
        ``c = B_M d_max^2 epsilon / (2 rho)`` for "torque" (``B_M >= ||Lambda^-1||``,
        ``d_max >= ||d||`` N m; docs/lemma3.md). So ``dV/dt < 0`` for
        ``||e|| > delta = sqrt(c / lambda_min(P))`` and ``||e||`` ends within
        ``sqrt(lambda_max(Q) / lambda_min(Q)) delta``. The discontinuous law (epsilon = None)
        predicts 0 (in continuous time).
        """
        if self.epsilon is None:
            return 0.0
        if self.design == "torque":
            if B_M is None or d_max is None:
                raise InputError("B_M" if B_M is None else "d_max", None,
                                 "a bound (float) for the torque design's ultimate bound")
            c = B_M * d_max**2 * self.epsilon / (2.0 * rho)
        else:
            c = rho * self.epsilon / 2.0
        lq, lp = np.linalg.eigvalsh(self.Q), np.linalg.eigvalsh(self.P)
        return float(np.sqrt(lq[-1] / lq[0]) * np.sqrt(c / lp[0]))
