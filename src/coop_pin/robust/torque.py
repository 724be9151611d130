"""The torque-level robust term: its sufficient gain per sample and the exact requirement.

With ``tau = Lambda_hat v0 + Gamma_hat + tau_r``, ``tau_r = rho' z / ||z||``, ``z = D^T Q e``
(:mod:`.designs`), the true closed loop is ``e_dot = H e - D Lambda^-1 (tau_r + d)`` with the
torque disturbance ``d = (Lambda_hat - Lambda) v0 + Gamma_hat - Gamma`` and
``dV/dt = -e^T P e - 2 z^T Lambda^-1 (tau_r + d)``. With ``A = Lambda^-1`` and
``||A^1/2 z|| >= ||z|| / sqrt(lambda_max(Lambda))``, ``|z^T A d| <= ||A^1/2 z|| ||A^1/2 d||``:

    z^T A (tau_r + d) >= ||A^1/2 z|| (rho' ||A^1/2 z|| / ||z|| - ||A^1/2 d||) >= 0
    if rho' >= sqrt(cond(Lambda)) ||d||,  ||d|| <= ||Lambda_hat - Lambda|| ||v0|| + ||Gamma_hat - Gamma||,

so ``dV/dt <= -e^T P e`` outside the layer (docs/lemma3.md, "torque-level design"). No alpha < 1
is needed: ``Lambda^-1`` is positive definite whatever the estimate.

The exact requirement at one state, for every ``||v0|| <= r`` and every direction ``z``, is

    rho'_exact = max_{||z|| = 1} (r ||(Lambda_hat - Lambda) A z|| + z^T A (Gamma_hat - Gamma)) / (z^T A z),

found here by local maximization over the unit sphere from several starts (not from the bound).
"""

from __future__ import annotations

import numpy as np
from scipy.optimize import minimize

from coop_pin.robust.model_errors import ModelErrorTerms


def sufficient_gain(terms: ModelErrorTerms, r: float) -> np.ndarray:
    """``sqrt(cond(Lambda)) (||Lambda_hat - Lambda|| r + ||Gamma_hat - Gamma||)`` per sample, N m.

    ``r`` bounds ``||v0|| = ||xi_dd^d + K e||``, rad/s^2; ``terms`` at B samples gives (B,).
    """
    return np.sqrt(terms.cond) * (terms.inertia_error * r + terms.phi)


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
