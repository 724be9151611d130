"""The compiled Lemma 3 kernel (``coop_pin.kernels._kernels.lemma3_terms``) behind the sweep.

:meth:`coop_pin.robust.bounds.UncertainSet.terms` evaluates Lemma 3's terms with this kernel
where ``coop_pin.kernels.compiled("lemma3")`` (built, not switched to the reference) and the estimate is
one it knows (:class:`~.uncertainty.ModelEstimate`, :class:`~.uncertainty.DiagonalEstimate`);
the Python path, :meth:`~coop_pin.robust.bounds.UncertainSet.reference_terms` (the models of
:mod:`.batch`, the terms of :func:`.terms.error_terms`), stays the documented reference and the
tests' oracle (tests/test_compiled_lemma3.py: each term within its backward-error bound). The
kernel (src/cpp/coop_pin/lemma3.hpp) computes the same models: the crba and rnea(q, v, 0)
recursions of the low end and the estimate over one shared kinematic pass, the payload's part
of the high end as t times its dynamic parameters on its body (exact: Lambda and Gamma are
linear in them),
and the same spectral norms as extreme eigenvalues of symmetric matrices
(``||E|| = sqrt(lambda_max(E^T E))``), without eigenvectors.
"""

from __future__ import annotations

import numpy as np

from coop_pin import kernels
from coop_pin.model.arm import Arm
from coop_pin.robust.model_errors import ModelErrorTerms
from coop_pin.robust.uncertain_models import N_THREADS, PARALLEL_MIN_BATCH, DiagonalEstimate, Estimate, ModelEstimate


def estimate_models(estimate: Estimate):
    """``(estimate model or None, c, gamma model or None)`` of the kernel for ``estimate``, or None
    for an estimate it does not know (which then runs on the reference)."""
    if type(estimate) is ModelEstimate:
        return estimate.arm.model, 0.0, estimate.arm.model
    if type(estimate) is DiagonalEstimate:
        return None, float(estimate.c), None if estimate.gamma_arm is None else estimate.gamma_arm.model
    return None


def compiled_terms(true_lo: Arm, true_hi: Arm | None, t, estimate: Estimate, q, v,
                   num_threads: int = N_THREADS, eigenvalues: bool = True) -> ModelErrorTerms | None:
    """Lemma 3's terms by the kernel, or None where the reference must run instead.

    Parameters
    ----------
    true_lo, true_hi : Arm
        The true robot at the two ends of the payload range; ``true_hi`` None for a point range,
        else ``true_lo`` with one body's inertia changed (the payload; ``UncertainSet.ends`` are).
    t : ndarray, shape (B,)
        Payload fraction per sample: ``Lambda = Lambda_lo + t (Lambda_hi - Lambda_lo)``, likewise
        Gamma (read only with ``true_hi``).
    estimate : Estimate
    q, v : ndarray, shape (B, n)
        Joint positions (rad) and velocities (rad/s), already checked.
    eigenvalues : bool
        False: the kernel computes the terms of :data:`~.model_errors.GAMMA_TERMS` alone (same
        values, no eigenvalue work) and the record's other fields are NaN.

    Returns
    -------
    ModelErrorTerms or None
        None when the kernel is not compiled (not built, or switched to the reference), the
        estimate or the arm (its joint count outside ``LEMMA3_MIN_NV .. LEMMA3_MAX_NV``, 6 .. 7) is
        not one the kernel takes, or a sample's status (``Lemma3Status`` of the extension) says its
        Lambda is not positive definite or it failed (the reference then raises its own error). The
        kernel's rows are named by the extension's ``LEMMA3_TERMS`` and the record is built by those names.
    """
    models = estimate_models(estimate)
    if not (kernels.compiled("lemma3") and models is not None
            and kernels.EXTENSION.LEMMA3_MIN_NV <= true_lo.nv <= kernels.EXTENSION.LEMMA3_MAX_NV):
        return None
    est, c, gamma = models
    t = np.zeros(0) if true_hi is None else np.ascontiguousarray(t, dtype=float)
    threads = num_threads if len(q) >= PARALLEL_MIN_BATCH else 1
    out = kernels.EXTENSION.lemma3_terms(true_lo.model, None if true_hi is None else true_hi.model, est, c, gamma,
                                          np.ascontiguousarray(q, dtype=float), np.ascontiguousarray(v, dtype=float),
                                          t, threads, eigenvalues)
    if out.status.any():                        # a Lambda not positive definite, or a sample that failed
        return None
    return ModelErrorTerms(**dict(zip(kernels.EXTENSION.LEMMA3_TERMS, out.terms)))   # rows by name (lemma3.hpp)
