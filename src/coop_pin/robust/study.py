"""The gain each robust design needs on one arm and uncertainty set (docs/lemma3.md, "numbers").

One Sobol sweep with local refinement (:func:`.bounds.sweep_bounds`) gives the suprema that
the book, weighted and torque-level gain conditions use (:func:`.gain.design_gains`); on a
second, smaller set of fresh Sobol states the exact torque-level requirement is computed
per sample (:func:`.torque.exact_gain`) next to the per-sample sufficient gain, so the
looseness of each step of the bound is visible. Torques are also given as fractions of the
arm's joint torque limits (``Arm.effort_limit``): a robust torque of norm rho' can point along
any joint axis, so ``rho' / min(limit)`` > 1 means some direction needs more than a joint has.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from coop_pin.robust.bounds import LemmaBounds, UncertainSet, sobol_points, sweep_bounds
from coop_pin.robust.gain import DesignGains, design_gains
from coop_pin.robust.torque import exact_gain, sufficient_gain
from coop_pin.robust.uncertainty import as_estimate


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
    suff = sufficient_gain(uset.terms(est, x), gains.r)
    limits = np.asarray(uset.nominal.effort_limit, dtype=float)
    return DesignStudy(bounds, gains, n_exact, float(exact.max()), float(suff.max()), float((suff / exact).min()),
                       float(limits.min()), float(limits.max()))
