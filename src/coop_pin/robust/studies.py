"""Studies on the robust designs: the gain each needs on one arm and uncertainty set
(:func:`design_study`), and Lemma 3's proof step at one state in the Euclidean and weighted
norms (:func:`proof_step`); docs/lemma3.md.

One Sobol sweep with local refinement (:func:`.sweep.sweep_bounds`) gives the suprema that
the book, weighted and torque-level gain conditions use (:func:`.gains.design_gains`); on a
second, smaller set of fresh Sobol states the exact torque-level requirement is computed
per sample (:func:`.gains.exact_gain`) next to the per-sample sufficient gain
(:func:`.gains.torque_gain` of the per-sample terms), so the looseness of each step of the bound
is visible. Torques are also given as fractions of the
arm's joint torque limits (``Arm.effort_limit``): a robust torque of norm rho' can point along
any joint axis, so ``rho' / min(limit)`` > 1 means some direction needs more than a joint has.

The proof step: where the Euclidean step fails and what the weighted one needs. The proof needs
the sliding drift ``s = u^T (eta - w) <= 0`` for ``w`` along u (:mod:`.controllers`), with
``eta = E (v0 + w) - Lambda^-1 (Gamma_hat - Gamma)``, ``E = I - Lambda^-1 Lambda_hat`` (3.78).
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
giving ``s <= 0`` for ``rho >= rho_W`` (:func:`coop_pin.robust.gains.weighted_gain`) whenever
``alpha_L < 1`` (docs/lemma3.md).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from coop_pin.robust.controllers import sliding_drift, sliding_term
from coop_pin.robust.gains import DesignGains, design_gains, exact_gain, torque_gain, weighted_gain
from coop_pin.robust.model_errors import error_terms
from coop_pin.robust.sweep import LemmaBounds, UncertainSet, sobol_points, sweep_bounds
from coop_pin.robust.uncertain_models import as_estimate


@dataclass
class DesignStudy:
    """Gains of the three designs for one arm, uncertainty set and estimate.

    Attributes
    ----------
    bounds : LemmaBounds           refined suprema (3.74)-(3.76) and the designs' terms
    gains : DesignGains            book / weighted / torque gains from those suprema
    n_exact : int                  fresh states where the exact requirement was computed
    exact_max : float              max of the exact torque-level requirement there, N m
    sufficient_max : float         max of sqrt(cond)(||Lambda_hat - Lambda|| r + ||dGamma||) there, N m
    looseness_min : float          min over those states of sufficient / exact (>= 1)
    effort_min, effort_max : float smallest and largest joint torque limit, N m
    """

    bounds: LemmaBounds
    gains: DesignGains
    n_exact: int
    exact_max: float
    sufficient_max: float
    looseness_min: float
    effort_min: float
    effort_max: float

    def fraction(self, torque: float) -> float:
        """``torque / min(effort limit)``: > 1 when some joint direction cannot deliver it."""
        return float(torque / self.effort_min)


def design_study(uset: UncertainSet, estimate, n_samples: int, Q_M: float, Kp, Kd, e_max: float,
                 n_exact: int = 1024, seed: int = 0) -> DesignStudy:
    """Sweep ``n_samples`` states (refined) and ``n_exact`` fresh ones (exact requirement)."""
    est = as_estimate(estimate)
    bounds = sweep_bounds(uset, est, n_samples, seed=seed)
    gains = design_gains(bounds, Q_M, Kp, Kd, e_max)
    x = sobol_points(uset.dim, 0, n_exact, seed + 1)
    q, v, m = uset.states(x)
    L, G = uset.true_model(q, v, m)
    exact = exact_gain(L, est.inertia(q), est.nonlinear(q, v) - G, gains.r, seed=seed)
    terms = uset.terms(est, x)
    suff = torque_gain(terms.cond, terms.inertia_error, gains.r, terms.phi)
    limits = np.asarray(uset.nominal.effort_limit, dtype=float)
    return DesignStudy(bounds, gains, n_exact, float(exact.max()), float(suff.max()), float((suff / exact).min()),
                       float(limits.min()), float(limits.max()))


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
