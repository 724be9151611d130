"""Gains of the robust designs on top of (2.5): each gain condition written once.

Book design (3.72). The proof of Lemma 3 cites Spong, Hutchinson, Vidyasagar, *Robot Modeling
and Control* (2006), section 8.4.1: with ``||xi_dd^d|| <= Q_M`` (3.74),
``||I - Lambda^-1 Lambda_hat|| <= alpha < 1`` (3.75), ``||Gamma_hat - Gamma|| <= Phi`` (3.76),
``||Lambda^-1|| <= B_M`` and
``mu = xi_dd^d + K e + w`` with ``K = [K_P K_D]``, ``e = (xi_tilde, xi_tilde_dot)``,
``||w|| = rho``, the error (3.78) obeys

    ||eta|| <= alpha (Q_M + ||K|| ||e|| + rho) + B_M Phi,

so ``||eta|| <= rho`` (what the sliding argument needs) holds for

    rho >= (alpha Q_M + alpha ||K|| ||e|| + B_M Phi) / (1 - alpha),      alpha < 1 strictly.

The thesis' (3.79) ``rho >= ||Gamma_hat - Gamma||`` drops alpha and B_M (and compares an
acceleration gain with a torque); :func:`eta_check` shows states where it is not enough.

Weighted design: :func:`weighted_gain` (docs/lemma3.md).

Torque-level design (:func:`torque_gain`): with ``tau = Lambda_hat v0 + Gamma_hat + tau_r``,
``tau_r = rho' z / ||z||``, ``z = D^T Q e`` (:mod:`.controllers`), the true closed loop is
``e_dot = H e - D Lambda^-1 (tau_r + d)`` with the torque disturbance
``d = (Lambda_hat - Lambda) v0 + Gamma_hat - Gamma`` and
``dV/dt = -e^T P e - 2 z^T Lambda^-1 (tau_r + d)``. With ``A = Lambda^-1`` and
``||A^1/2 z|| >= ||z|| / sqrt(lambda_max(Lambda))``, ``|z^T A d| <= ||A^1/2 z|| ||A^1/2 d||``:

    z^T A (tau_r + d) >= ||A^1/2 z|| (rho' ||A^1/2 z|| / ||z|| - ||A^1/2 d||) >= 0
    if rho' >= sqrt(cond(Lambda)) ||d||,  ||d|| <= ||Lambda_hat - Lambda|| ||v0|| + ||Gamma_hat - Gamma||,

so ``dV/dt <= -e^T P e`` outside the layer (docs/lemma3.md, "torque-level design"). No alpha < 1
is needed: ``Lambda^-1`` is positive definite whatever the estimate.

The exact requirement at one state, for every ``||v0|| <= r`` and every direction ``z``, is

    rho'_exact = max_{||z|| = 1} (r ||(Lambda_hat - Lambda) A z|| + z^T A (Gamma_hat - Gamma)) / (z^T A z),

found by :func:`exact_gain` by local maximization over the unit sphere from several starts (not
from the bound).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.optimize import minimize

from coop_pin.model.errors import InputError
from coop_pin.robust.sweep import LemmaBounds, UncertainSet
from coop_pin.robust.uncertain_models import as_estimate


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


def torque_gain(cond, inertia_error, r: float, phi):
    """Gain of the torque-level design, N m: ``rho' = sqrt(kappa) (Delta r + Phi)``.

    ``kappa >= cond(Lambda)``, ``Delta >= ||Lambda_hat - Lambda||`` (kg m^2),
    ``r >= ||xi_dd^d + K e||`` (rad/s^2), ``Phi >= ||Gamma_hat - Gamma||`` (N m); the
    derivation is in this module's docstring. Suprema (floats) give the design's gain, a float;
    the per-sample terms (arrays (B,), e.g. of :class:`~.model_errors.ModelErrorTerms`) give the
    gain sufficient at each sample, (B,).
    """
    gain = np.sqrt(cond) * (inertia_error * r + phi)
    return float(gain) if np.ndim(gain) == 0 else gain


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


def _requirement(y, A, M, c, r):
    """``g(z)`` at ``z = y / ||y||`` per sample (B,) and its gradient with respect to y (B, n)."""
    ny = np.linalg.norm(y, axis=1, keepdims=True)
    z = y / ny
    Mz = np.einsum("bij,bj->bi", M, z)
    nMz = np.maximum(np.linalg.norm(Mz, axis=1, keepdims=True), 1e-300)
    Az = np.einsum("bij,bj->bi", A, z)
    num = r * nMz[:, 0] + np.einsum("bi,bi->b", z, c)
    den = np.einsum("bi,bi->b", z, Az)
    grad_z = (r * np.einsum("bji,bj->bi", M, Mz) / nMz + c) / den[:, None] - 2.0 * (num / den**2)[:, None] * Az
    grad_y = (grad_z - np.einsum("bi,bi->b", grad_z, z)[:, None] * z) / ny  # tangent to the sphere
    return num / den, grad_y


def exact_gain(Lambda, Lambda_hat, dGamma, r: float, n_random: int = 4, seed: int = 0,
               maxiter: int = 200) -> np.ndarray:
    """The smallest ``rho'`` with ``z^T Lambda^-1 (rho' z/||z|| + d) >= 0`` for all z, ||v0|| <= r.

    Parameters
    ----------
    Lambda, Lambda_hat : ndarray, shape (B, n, n)   true and estimated inertia, kg m^2
    dGamma : ndarray, shape (B, n)                  ``Gamma_hat - Gamma``, N m
    r : float                                       bound of ``||v0||``, rad/s^2

    Returns
    -------
    ndarray, shape (B,)
        Max over the local maxima from ``2 n + 2 + n_random`` starts per sample (eigenvectors
        of Lambda with both signs, ``+-Lambda^-1 dGamma``, seeded random), N m; a lower bound of
        the true maximum that local search makes tight in practice.
    """
    A = np.linalg.inv(Lambda)
    M = (Lambda_hat - Lambda) @ A
    c = np.einsum("bij,bj->bi", A, dGamma)
    B, n = c.shape
    _, V = np.linalg.eigh(Lambda)
    rng = np.random.default_rng(seed)
    starts = [s * V[:, :, k] for k in range(n) for s in (1.0, -1.0)]
    starts += [c, -c] + [rng.normal(size=(B, n)) for _ in range(n_random)]
    best = np.full(B, -np.inf)
    for y0 in starts:
        y0 = np.where(np.linalg.norm(y0, axis=1, keepdims=True) > 0, y0, 1.0)

        def f(x):
            g, dg = _requirement(x.reshape(B, n), A, M, c, r)
            return -g.sum(), -dg.ravel()

        res = minimize(f, y0.ravel(), jac=True, method="L-BFGS-B", options={"maxiter": maxiter})
        for y in (y0, res.x.reshape(B, n)):
            best = np.maximum(best, _requirement(y, A, M, c, r)[0])
    return best
