"""Per-sample model-error terms of Lemma 3 (alpha (3.75), Phi (3.76), ||Lambda^-1||, ||Lambda||)
and of the two designs beyond it (docs/lemma3.md): the Lambda_hat-weighted sliding term and the
torque-level robust term.

All norms are spectral (induced 2-) norms for matrices and Euclidean norms for vectors, as in
Spong, Hutchinson, Vidyasagar, *Robot Modeling and Control*, (8.72)-(8.74), the book [34]
that the proof of Lemma 3 follows.
"""

from __future__ import annotations

from dataclasses import dataclass, fields

import numpy as np

from coop_pin.model.arm import Arm
from coop_pin.robust.uncertain_models import as_estimate, batch_inertia, batch_nonlinear, check_batch


@dataclass
class ModelErrorTerms:
    """Lemma 3's model-error terms at B samples ``(q, v)``; every array has shape (B,).

    Attributes
    ----------
    alpha : ||I - Lambda^-1 Lambda_hat||, (3.75), dimensionless
    phi : ||Gamma_hat - Gamma||, (3.76), N m
    inv_inertia_norm : ||Lambda^-1|| = 1 / lambda_min(Lambda), 1/(kg m^2)
    inertia_norm : ||Lambda|| = lambda_max(Lambda), kg m^2
    inv_phi : ||Lambda^-1 (Gamma_hat - Gamma)||, the joint-acceleration error of (3.78)
        at ``mu = 0``, rad/s^2 (``<= inv_inertia_norm * phi``)
    alpha_radius : spectral radius of I - Lambda^-1 Lambda_hat, ``max |1 - eig(Lambda_hat,
        Lambda)|``; equals its norm in the Lambda-weighted norm ``||x||_Lambda = ||Lambda^1/2 x||``
        and is ``<= alpha``. It shows how much of alpha is due to the Euclidean norm of (3.75).
        It is also the norm of I - Lambda^-1 Lambda_hat in the *estimate's* weighted norm
        ``||Lambda_hat^1/2 x||`` (docs/lemma3.md), which the weighted design uses.
    cond : condition number lambda_max(Lambda) / lambda_min(Lambda) of the torque-level gain
    inertia_error : ||Lambda_hat - Lambda||, kg m^2
    sym_deficit : ``-lambda_min(sym(Lambda^-1 Lambda_hat))``; ``>= 0`` where the Euclidean
        relaxation "sym(Lambda^-1 Lambda_hat) > 0" fails, so no gain of (3.72) gives dV/dt < 0
    estimate_norm : ||Lambda_hat||, kg m^2
    inv_phi_weighted : ``||Lambda_hat^1/2 Lambda^-1 (Gamma_hat - Gamma)||``, the Gamma term of
        the weighted design's gain, rad/s^2 (kg m^2)^1/2
    """

    alpha: np.ndarray
    phi: np.ndarray
    inv_inertia_norm: np.ndarray
    inertia_norm: np.ndarray
    inv_phi: np.ndarray
    alpha_radius: np.ndarray
    cond: np.ndarray
    inertia_error: np.ndarray
    sym_deficit: np.ndarray
    estimate_norm: np.ndarray
    inv_phi_weighted: np.ndarray


#: the names of the terms, in the order of the fields: the one list that the sweep, its chunk
#: records, the campaign store and the report read
TERM_NAMES = tuple(f.name for f in fields(ModelErrorTerms))
#: the terms of Gamma and Gamma_hat (with Lambda and Lambda_hat), the only ones that depend on the
#: joint velocities; none of them is an eigenvalue (the compiled kernel computes them alone on request)
GAMMA_TERMS = frozenset({"phi", "inv_phi", "inv_phi_weighted"})
#: the terms that :func:`error_terms` computes from Lambda and Lambda_hat alone: functions of q and
#: the payload, not of the joint velocities
VELOCITY_FREE = frozenset(TERM_NAMES) - GAMMA_TERMS
#: the terms of Lambda_hat alone: functions of q only, not of the (true) payload either
PAYLOAD_FREE = frozenset({"estimate_norm"})


def error_terms(Lambda, Gamma, Lambda_hat, Gamma_hat) -> ModelErrorTerms:
    """Lemma 3's terms from stacked true and estimated models.

    Parameters
    ----------
    Lambda, Lambda_hat : ndarray, shape (B, n, n)
        True and estimated joint-space inertia, symmetric.
    Gamma, Gamma_hat : ndarray, shape (B, n)
        True and estimated nonlinear torques.
    """
    eig = np.linalg.eigvalsh(Lambda)
    dGamma = Gamma_hat - Gamma
    X = np.linalg.solve(Lambda, np.concatenate([Lambda_hat, dGamma[:, :, None]], axis=2))
    n = Lambda.shape[1]
    LinvLh, b = X[:, :, :n], X[:, :, n]  # Lambda^-1 Lambda_hat, Lambda^-1 (Gamma_hat - Gamma)
    alpha = np.linalg.svd(np.eye(n) - LinvLh, compute_uv=False)[:, 0]
    Linv = np.linalg.inv(np.linalg.cholesky(Lambda))  # Lambda = L L^T
    gen = np.linalg.eigvalsh(Linv @ Lambda_hat @ np.swapaxes(Linv, 1, 2))  # eig(Lambda_hat, Lambda)
    radius = np.maximum(np.abs(1.0 - gen[:, 0]), np.abs(1.0 - gen[:, -1]))
    sym = np.linalg.eigvalsh(0.5 * (LinvLh + np.swapaxes(LinvLh, 1, 2)))[:, 0]
    est_eig = np.linalg.eigvalsh(Lambda_hat)[:, -1]
    dL = np.abs(np.linalg.eigvalsh(Lambda_hat - Lambda)).max(axis=1)
    weighted = np.sqrt(np.maximum(np.einsum("bi,bij,bj->b", b, Lambda_hat, b), 0.0))
    return ModelErrorTerms(alpha, np.linalg.norm(dGamma, axis=1), 1.0 / eig[:, 0], eig[:, -1],
                           np.linalg.norm(b, axis=1), radius, eig[:, -1] / eig[:, 0], dL, -sym, est_eig, weighted)


def model_error_terms(true_arm: Arm, estimated, q, v) -> ModelErrorTerms:
    """Lemma 3's terms (3.75)-(3.76) of ``estimated`` against ``true_arm`` at states ``(q, v)``.

    Parameters
    ----------
    true_arm : Arm
        The robot whose dynamics (2.4) are controlled.
    estimated : Arm or Estimate
        Source of ``Lambda_hat``, ``Gamma_hat`` in (2.5).
    q, v : array_like, shape (B, n)
        Joint positions (rad) and velocities (rad/s).
    """
    q, v = check_batch(true_arm, q, "q"), check_batch(true_arm, v, "v")
    est = as_estimate(estimated)
    return error_terms(batch_inertia(true_arm, q), batch_nonlinear(true_arm, q, v), est.inertia(q),
                       est.nonlinear(q, v))
