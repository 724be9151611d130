"""Lemma 3 of the thesis evaluated on real arm models: robust feedback linearization bounds.

Modules: :mod:`.uncertainty` (true robot, estimate designs), :mod:`.batch` (batched
Pinocchio dynamics), :mod:`.terms` (alpha, Phi, ||Lambda^-1||, ||Lambda|| per sample).
"""

from .terms import ModelErrorTerms, error_terms, model_error_terms
from .uncertainty import (DiagonalEstimate, Estimate, ModelEstimate, as_estimate, nominal_estimate,
                          payload_estimate, perturbed)

__all__ = [
    "ModelErrorTerms", "error_terms", "model_error_terms", "DiagonalEstimate", "Estimate", "ModelEstimate",
    "as_estimate", "nominal_estimate", "payload_estimate", "perturbed",
]
