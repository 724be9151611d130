"""Sliding gain rho of the robust law (3.72): the book condition against the thesis' (3.79).

The proof of Lemma 3 cites Spong, Hutchinson, Vidyasagar, *Robot Modeling and Control*
(2006), section 8.4.1: with ``||xi_dd^d|| <= Q_M`` (3.74), ``||I - Lambda^-1 Lambda_hat||
<= alpha < 1`` (3.75), ``||Gamma_hat - Gamma|| <= Phi`` (3.76), ``||Lambda^-1|| <= B_M`` and
``mu = xi_dd^d + K e + w`` with ``K = [K_P K_D]``, ``e = (xi_tilde, xi_tilde_dot)``,
``||w|| = rho``, the error (3.78) obeys

    ||eta|| <= alpha (Q_M + ||K|| ||e|| + rho) + B_M Phi,

so ``||eta|| <= rho`` (what the sliding argument needs) holds for

    rho >= (alpha Q_M + alpha ||K|| ||e|| + B_M Phi) / (1 - alpha),      alpha < 1 strictly.

The thesis' (3.79) ``rho >= ||Gamma_hat - Gamma||`` drops alpha and B_M (and compares an
acceleration gain with a torque); :func:`eta_check` shows states where it is not enough.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from coop_pin.model.errors import InputError
from coop_pin.robust.bounds import LemmaBounds, UncertainSet
from coop_pin.robust.uncertainty import as_estimate


def gain_norm(Kp, Kd) -> float:
    """Spectral norm of ``K = [K_P K_D]``, shape (n, 2n)."""
    return float(np.linalg.norm(np.hstack([np.atleast_2d(Kp), np.atleast_2d(Kd)]), 2))


def book_gain(alpha: float, Q_M: float, K_norm: float, e_max: float, B_M: float, phi: float) -> float:
    """``rho = (alpha Q_M + alpha ||K|| e_max + B_M Phi) / (1 - alpha)``, rad/s^2 ([34] section 8.4)."""
    if not alpha < 1.0:
        raise InputError("alpha", alpha, "alpha < 1 strictly: the book gain divides by 1 - alpha, "
                         "and assumption (3.75) fails for this estimate")
    return (alpha * Q_M + alpha * K_norm * e_max + B_M * phi) / (1.0 - alpha)


@dataclass
class SlidingGains:
    """Both sliding gains for one arm, estimate and uncertainty set.

    Attributes
    ----------
    book : float      book condition with the refined suprema; ``inf`` where alpha >= 1
    thesis : float    (3.79): ``rho = Phi``
    alpha, phi, B_M, Q_M, K_norm, e_max : float   the inputs (refined suprema; Q_M rad/s^2;
        ||K|| 1/s^2 or 1/s; e_max a bound of ||(xi_tilde, xi_tilde_dot)|| for which rho holds)
    """

    book: float
    thesis: float
    alpha: float
    phi: float
    B_M: float
    Q_M: float
    K_norm: float
    e_max: float


def sliding_gains(bounds: LemmaBounds, Q_M: float, Kp, Kd, e_max: float) -> SlidingGains:
    """Book and thesis sliding gains from refined suprema ``bounds``."""
    a, phi, B_M, K = bounds.alpha.refined, bounds.phi.refined, bounds.B_M.refined, gain_norm(Kp, Kd)
    book = book_gain(a, Q_M, K, e_max, B_M, phi) if a < 1.0 else np.inf
    return SlidingGains(book, phi, a, phi, B_M, Q_M, K, e_max)


@dataclass
class EtaCheck:
    """Realized error terms (3.78) at ``e -> 0``, ``xi_dd^d = 0``, ``w = rho d`` (unit d).

    With ``e -> 0`` the direction ``d = u/||u||`` of (3.72) is free (choose ``xi_tilde_dot``),
    so these states are admissible. Arrays have shape (B,).

    Attributes
    ----------
    eta_norm : max over tried d of ||eta||: ``> rho`` violates the bound ||eta|| <= rho
    drift : max over tried d of ``d^T eta``: ``> rho`` means ``dV/dt > 0`` near ``e = 0``
        (``dV/dt = -e^T P e + 2 ||u|| (d^T eta - rho)``), the sliding condition itself fails
    upper : ``alpha rho + ||Lambda^-1 (Gamma_hat - Gamma)||``, the bound of ||eta|| there
    """

    eta_norm: np.ndarray
    drift: np.ndarray
    upper: np.ndarray


def eta_check(uset: UncertainSet, estimate, x: np.ndarray, rho: float) -> EtaCheck:
    """Evaluate (3.78) at unit-cube points ``x`` (B, dim) with ``mu = w``, ``||w|| = rho``."""
    q, v, m = uset.states(x)
    est = as_estimate(estimate)
    L, G = uset.true_model(q, v, m)
    n = L.shape[1]
    X = np.linalg.solve(L, np.concatenate([est.inertia(q), (est.nonlinear(q, v) - G)[:, :, None]], axis=2))
    A, b = np.eye(n) - X[:, :, :n], X[:, :, n]  # eta = A mu - b, (3.78)
    _, s, Vt = np.linalg.svd(A)
    _, E = np.linalg.eigh(0.5 * (A + np.swapaxes(A, 1, 2)))
    cands = [Vt[:, 0], -Vt[:, 0], E[:, :, -1], -E[:, :, -1], -_unit(np.einsum("bji,bj->bi", A, b)), -_unit(b)]
    eta = [np.einsum("bij,bj->bi", A, rho * d) - b for d in cands]
    eta_norm = np.max([np.linalg.norm(e, axis=1) for e in eta], axis=0)
    drift = np.max([np.einsum("bi,bi->b", d, e) for d, e in zip(cands, eta)], axis=0)
    return EtaCheck(eta_norm, drift, s[:, 0] * rho + np.linalg.norm(b, axis=1))


def _unit(x: np.ndarray) -> np.ndarray:
    return x / np.maximum(np.linalg.norm(x, axis=1, keepdims=True), 1e-300)


def weighted_gain(alpha_L: float, estimate_norm: float, r: float, inv_phi_weighted: float) -> float:
    """Gain of the Lambda_hat-weighted design, rad/s^2 (kg m^2)^1/2 (docs/lemma3.md).

    ``rho_W = (alpha_L sqrt(||Lambda_hat||) r + ||Lambda_hat^1/2 Lambda^-1 (Gamma_hat - Gamma)||)
    / (1 - alpha_L)`` with ``alpha_L = ||I - Lambda^-1 Lambda_hat||_(Lambda_hat)`` (the spectral
    radius, ``ModelErrorTerms.alpha_radius``) and ``r >= ||xi_dd^d + K e||``; it needs
    ``alpha_L < 1``, i.e. ``0 < Lambda_hat < 2 Lambda``.
    """
    if not alpha_L < 1.0:
        raise InputError("alpha_L", alpha_L, "alpha_L < 1 strictly (Lambda_hat < 2 Lambda): the weighted gain "
                         "divides by 1 - alpha_L")
    return (alpha_L * np.sqrt(estimate_norm) * r + inv_phi_weighted) / (1.0 - alpha_L)


def torque_gain(cond: float, inertia_error: float, r: float, phi: float) -> float:
    """Gain of the torque-level design, N m: ``rho' = sqrt(kappa) (Delta r + Phi)``.

    ``kappa >= cond(Lambda)``, ``Delta >= ||Lambda_hat - Lambda||`` (kg m^2),
    ``r >= ||xi_dd^d + K e||`` (rad/s^2), ``Phi >= ||Gamma_hat - Gamma||`` (N m); see
    :mod:`coop_pin.robust.torque` for the derivation.
    """
    return float(np.sqrt(cond) * (inertia_error * r + phi))


@dataclass
class DesignGains:
    """The gain each design needs over an uncertainty set, and the torque it can command.

    Attributes
    ----------
    r : float            ``Q_M + ||K|| e_max``, the bound of ``||xi_dd^d + K e||``, rad/s^2
    book : float         rad/s^2, ``inf`` where alpha >= 1
    weighted : float     rad/s^2 (kg m^2)^1/2, ``inf`` where alpha_L >= 1
    torque : float       N m
    book_torque, weighted_torque : float
        Bounds of the robust torque ``||Lambda_hat w||`` they command: ``||Lambda_hat|| rho``
        and ``sqrt(||Lambda_hat||) rho_W``, N m (``torque`` is its own).
    """

    r: float
    book: float
    weighted: float
    torque: float
    book_torque: float
    weighted_torque: float


def design_gains(bounds: LemmaBounds, Q_M: float, Kp, Kd, e_max: float) -> DesignGains:
    """Book, weighted and torque-level gains from refined suprema ``bounds``."""
    r = Q_M + gain_norm(Kp, Kd) * e_max
    b = bounds
    book = sliding_gains(b, Q_M, Kp, Kd, e_max).book
    aL, Lh = b.alpha_radius.refined, b.estimate_norm.refined
    weighted = weighted_gain(aL, Lh, r, b.inv_phi_weighted.refined) if aL < 1.0 else np.inf
    torque = torque_gain(b.cond.refined, b.inertia_error.refined, r, b.phi.refined)
    return DesignGains(r, book, weighted, torque, Lh * book, np.sqrt(Lh) * weighted)
