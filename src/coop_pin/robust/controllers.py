"""Robust joint-space tracking of Lemma 3, eqs. (3.71)-(3.73), on top of (2.5), and the robust
term of its three designs.

With ``e = (xi_tilde, xi_tilde_dot)``, ``xi_tilde = xi^d - xi`` (thesis sign), the closed loop
of (2.4), (2.5), (3.71) is ``e_dot = H e + D (eta - w)`` with ``H = [[0, I], [-K_P, -K_D]]``,
``D = [0; I]`` and eta of (3.78). ``Q`` solves ``H^T Q + Q H = -P`` and ``u = D^T Q e`` (3.73);
``V = e^T Q e`` gives ``dV/dt = -e^T P e + 2 u^T (eta - w)``.

(3.73) as printed stacks ``(xi_tilde, xi_tilde_dot, xi)`` (3n entries) against a 2n x 2n ``Q``;
the book [34, (8.79)] and this module use ``e = (xi_tilde, xi_tilde_dot)``.

Every design commands ``tau = Lambda_hat (v0 + w) + Gamma_hat`` with ``v0 = xi_dd^d + K e``
(the outer loop (3.71) without its robust part) and differs in the acceleration term ``w``
(:func:`sliding_term`, docs/lemma3.md):

- ``"book"``: ``w = rho u / ||u||`` (3.72), rho in rad/s^2;
- ``"weighted"``: ``w = rho Lambda_hat^-1 u / ||u||_(Lambda_hat^-1)`` with
  ``||u||_W = sqrt(u^T W u)``: the direction of (3.72) in the estimate's metric, rho in
  rad/s^2 (kg m^2)^1/2 (``||w||_(Lambda_hat) = rho``);
- ``"torque"``: ``Lambda_hat w = tau_r = rho u / ||u||``, a torque-level term, rho in N m.

With the boundary layer of width ``epsilon`` the unit direction ``u / ||u||_N`` becomes
``u / epsilon`` where ``||u||_N < epsilon`` (``N`` the design's norm of u: Euclidean for book and
torque, ``Lambda_hat^-1``-weighted for weighted). For the true model ``Lambda, Gamma`` (2.4)
the closed loop is ``e_dot = H e + D (v0 - xi_dd)``, so ``V = e^T Q e`` has
``dV/dt = -e^T P e + 2 s`` with the sliding drift ``s = u^T (v0 - Lambda^-1 (tau - Gamma))``
(:func:`sliding_drift`); each design's gain condition (:mod:`.gains`) makes ``s <= 0`` outside
the layer.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
from scipy.linalg import solve_continuous_lyapunov

from coop_pin.model import checks as check
from coop_pin.model.errors import InputError
from coop_pin.robust.uncertain_models import as_estimate

DESIGNS = ("book", "weighted", "torque")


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
        The robust term, see :func:`sliding_term`.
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


def check_design(design: str) -> str:
    """``design`` if it is one of :data:`DESIGNS`, else InputError naming it."""
    return check.one_of("design", design, DESIGNS)


def layer_norm(design: str, Lambda_hat, u) -> np.ndarray:
    """The design's norm of ``u`` (B, n): ``||u||`` (book, torque) or ``sqrt(u^T Lambda_hat^-1 u)``."""
    if design == "weighted":
        return np.sqrt(np.einsum("bi,bi->b", u, np.linalg.solve(Lambda_hat, u[:, :, None])[:, :, 0]))
    return np.linalg.norm(u, axis=1)


def sliding_term(design: str, Lambda_hat, u, rho, epsilon: float | None = None) -> np.ndarray:
    """The acceleration term ``w`` (B, n) of ``design`` for ``u`` (B, n) and gains ``rho`` (B,).

    ``Lambda_hat`` (B, n, n) kg m^2 (unused by "book"); ``w = 0`` where ``u = 0``.
    """
    check_design(design)
    u, rho = np.atleast_2d(u), np.broadcast_to(np.asarray(rho, dtype=float), (np.atleast_2d(u).shape[0],))
    norm = layer_norm(design, Lambda_hat, u)
    scale = np.where(norm > 0.0, 1.0 / np.where(norm > 0.0, norm, 1.0), 0.0)
    if epsilon is not None:
        scale = np.where(norm < epsilon, 1.0 / epsilon, scale)
    direction = rho[:, None] * scale[:, None] * u
    if design == "book":
        return direction
    return np.linalg.solve(Lambda_hat, direction[:, :, None])[:, :, 0]


def sliding_drift(Lambda, Lambda_hat, dGamma, v0, u, w) -> np.ndarray:
    """``s = u^T (v0 - Lambda^-1 (Lambda_hat (v0 + w) + Gamma_hat - Gamma))`` per sample, (B,).

    Parameters
    ----------
    Lambda, Lambda_hat : (B, n, n) true and estimated inertia, kg m^2
    dGamma : (B, n) ``Gamma_hat - Gamma``, N m
    v0, w : (B, n) outer loop without and with its robust term, rad/s^2
    u : (B, n) ``D^T Q e``
    """
    tau = np.einsum("bij,bj->bi", Lambda_hat, v0 + w) + dGamma
    return np.einsum("bi,bi->b", u, v0 - np.linalg.solve(Lambda, tau[:, :, None])[:, :, 0])
