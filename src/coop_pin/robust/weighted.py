"""Lemma 3's proof step in a weighted norm: where the Euclidean step fails and what the weighted one needs.

The proof needs the sliding drift ``s = u^T (eta - w) <= 0`` for ``w`` along u (:mod:`.designs`),
with ``eta = E (v0 + w) - Lambda^-1 (Gamma_hat - Gamma)``, ``E = I - Lambda^-1 Lambda_hat`` (3.78).
For the direction of (3.72), ``w = rho u / ||u||``,

    s = u^T (E v0 - Lambda^-1 (Gamma_hat - Gamma)) - rho u^T Lambda^-1 Lambda_hat u / ||u||,

so some finite rho works for every u at a state if and only if sym(Lambda^-1 Lambda_hat) is
positive definite (the "Euclidean relaxation"); where it is not, along its eigenvector of a
negative eigenvalue ``s`` *grows* with rho and no gain of (3.72) helps. The Lambda-weighted
norm does not change this: the bound ``u^T eta <= ||u||_(Lambda^-1) ||eta||_Lambda`` pays for the
Euclidean w with ``||u||_(Lambda^-1) / ||u||``, i.e. it needs ``alpha_L sqrt(cond Lambda) < 1``,
and the direction matched to that norm, ``Lambda^-1 u``, needs the true Lambda. The estimate's
metric does both: ``||E||_(Lambda_hat) = ||I - Lambda_hat^1/2 Lambda^-1 Lambda_hat^1/2|| = alpha_L``
(the same spectral radius), and ``w = rho Lambda_hat^-1 u / ||u||_(Lambda_hat^-1)`` is computable,
giving ``s <= 0`` for ``rho >= rho_W`` (:func:`coop_pin.robust.gain.weighted_gain`) whenever
``alpha_L < 1`` (docs/lemma3.md).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from coop_pin.robust.designs import sliding_drift, sliding_term
from coop_pin.robust.gain import weighted_gain
from coop_pin.robust.model_errors import error_terms


@dataclass
class ProofStep:
    """The proof step at one state ``(Lambda, Lambda_hat, Gamma_hat - Gamma)``.

    Attributes
    ----------
    alpha, alpha_L : Euclidean (3.75) and weighted alpha
    sym_min : lambda_min(sym(Lambda^-1 Lambda_hat)); < 0: (3.72) fails along ``u``
    u : (n,) unit eigenvector of sym(Lambda^-1 Lambda_hat) for sym_min
    v0 : (n,) the worst ``||v0|| = r`` for ``u`` in the book drift, rad/s^2
    rho : (k,) gains tried, rad/s^2
    book_drift : (k,) ``s`` of (3.72) at ``(u, v0)`` for each rho
    rho_W : the weighted design's gain here (inf where alpha_L >= 1)
    weighted_drift : ``s`` of the weighted design at ``(u, v0)`` and ``rho_W`` (<= 0 if it holds)
    """

    alpha: float
    alpha_L: float
    sym_min: float
    u: np.ndarray
    v0: np.ndarray
    rho: np.ndarray
    book_drift: np.ndarray
    rho_W: float
    weighted_drift: float


def proof_step(Lambda, Lambda_hat, dGamma, r: float, rho=(0.0, 1e1, 1e2, 1e3, 1e4)) -> ProofStep:
    """Evaluate both proof steps at one state; ``Lambda``, ``Lambda_hat`` (n, n) kg m^2,
    ``dGamma = Gamma_hat - Gamma`` (n,) N m, ``r >= ||v0||`` rad/s^2, gains ``rho`` rad/s^2."""
    n = len(dGamma)
    terms = error_terms(Lambda[None], np.zeros((1, n)), Lambda_hat[None], dGamma[None])   # alpha, alpha_L, ...
    LinvLh = np.linalg.solve(Lambda, Lambda_hat)
    E = np.eye(n) - LinvLh
    sym, vecs = np.linalg.eigh(0.5 * (LinvLh + LinvLh.T))
    u = vecs[:, 0]
    v0 = r * E.T @ u / max(np.linalg.norm(E.T @ u), 1e-300)  # maximizes u^T E v0
    alpha_L = float(terms.alpha_radius[0])
    rho = np.asarray(rho, dtype=float)
    stack = (np.repeat(a[None], len(rho), axis=0) for a in (Lambda, Lambda_hat, dGamma, v0, u))
    L, Lh, dG, V0, U = stack
    book = sliding_drift(L, Lh, dG, V0, U, sliding_term("book", Lh, U, rho))
    if alpha_L < 1.0:
        rho_W = weighted_gain(alpha_L, float(terms.estimate_norm[0]), r, float(terms.inv_phi_weighted[0]))
        w = sliding_term("weighted", Lh[:1], U[:1], rho_W)
        weighted = float(sliding_drift(L[:1], Lh[:1], dG[:1], V0[:1], U[:1], w)[0])
    else:
        rho_W, weighted = np.inf, np.nan
    return ProofStep(float(terms.alpha[0]), alpha_L, float(sym[0]), u, v0, rho, book, rho_W, weighted)
