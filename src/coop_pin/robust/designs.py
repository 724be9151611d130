"""The robust term of three designs on top of (2.5), and the sliding drift they must make negative.

Every design commands ``tau = Lambda_hat (v0 + w) + Gamma_hat`` with ``v0 = xi_dd^d + K e``
(the outer loop (3.71) without its robust part), ``e = (xi_tilde, xi_tilde_dot)``,
``u = D^T Q e`` (3.73), and differs in the acceleration term ``w`` (docs/lemma3.md):

- ``"book"``: ``w = rho u / ||u||`` (3.72), rho in rad/s^2;
- ``"weighted"``: ``w = rho Lambda_hat^-1 u / ||u||_(Lambda_hat^-1)`` with
  ``||u||_W = sqrt(u^T W u)``: the direction of (3.72) in the estimate's metric, rho in
  rad/s^2 (kg m^2)^1/2 (``||w||_(Lambda_hat) = rho``);
- ``"torque"``: ``Lambda_hat w = tau_r = rho u / ||u||``, a torque-level term, rho in N m.

With the boundary layer of width ``epsilon`` the unit direction ``u / ||u||_N`` becomes
``u / epsilon`` where ``||u||_N < epsilon`` (``N`` the design's norm of u: Euclidean for book and
torque, ``Lambda_hat^-1``-weighted for weighted). For the true model ``Lambda, Gamma`` (2.4)
the closed loop is ``e_dot = H e + D (v0 - xi_dd)``, so ``V = e^T Q e`` has
``dV/dt = -e^T P e + 2 s`` with the sliding drift ``s = u^T (v0 - Lambda^-1 (tau - Gamma))``;
each design's gain condition makes ``s <= 0`` outside the layer.
"""

from __future__ import annotations

import numpy as np

from coop_pin.model import checks as check

DESIGNS = ("book", "weighted", "torque")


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
