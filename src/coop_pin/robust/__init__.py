"""Lemma 3 of the thesis evaluated on real arm models, and robust designs that hold where it fails.

Modules: :mod:`.uncertainty` (true robot, estimate designs), :mod:`.batch` (batched
Pinocchio dynamics), :mod:`.model_errors` (alpha, Phi, ||Lambda^-1||, ||Lambda|| per sample),
:mod:`.bounds` (Sobol sweeps, refined suprema, failures of (3.75)), :mod:`.gain` (sliding
gain: book condition vs (3.79)), :mod:`.sweep` (chunked resumable on-disk sweep),
:mod:`.controller` ((3.71)-(3.73)), :mod:`.tracking_simulation` (single-arm RK4 closed loop),
:mod:`.taskspace` ((3.80)-(3.82)); beyond Lemma 3 (docs/lemma3.md): :mod:`.designs` (book,
weighted and torque-level robust terms, ``RobustTracker(design=...)``), :mod:`.weighted` (the
proof step in a weighted norm), :mod:`.torque` (sufficient and exact torque-level gains),
:mod:`.study` (the gain of each design per arm). Theorem 7 on the dual-Panda beam, which needs the
analysis package too, is in :mod:`coop_pin.experiments`.
"""

from coop_pin.robust.model_errors import ModelErrorTerms, error_terms, model_error_terms
from coop_pin.robust.uncertainty import (
                          DiagonalEstimate,
                          Estimate,
                          ModelEstimate,
                          as_estimate,
                          nominal_estimate,
                          payload_estimate,
                          perturbed,
)

__all__ = [
    "ModelErrorTerms", "error_terms", "model_error_terms", "DiagonalEstimate", "Estimate", "ModelEstimate",
    "as_estimate", "nominal_estimate", "payload_estimate", "perturbed",
]
