"""Lemma 3 of the thesis evaluated on real arm models, and robust designs that hold where it fails.

Modules, by concern: :mod:`.uncertain_models` (true robot, estimate designs, both batched over
samples), :mod:`.model_errors` (alpha, Phi, ||Lambda^-1||, ||Lambda|| and the designs' terms per
sample: ``ModelErrorTerms``, whose fields are the one list of term names), :mod:`.compiled_terms`
(the same terms by the compiled kernel), :mod:`.sweep` (Sobol sweep, top samples, refined suprema,
failures of (3.75), chunk records and their merge), :mod:`.gains` (book condition vs (3.79),
weighted and torque-level gains, the exact torque-level requirement), :mod:`.controllers`
((3.71)-(3.73), ``RobustTracker(design=...)`` with the book, weighted and torque-level robust
terms), :mod:`.tracking_simulation` (single-arm RK4 closed loop), :mod:`.task_space_disturbance`
((3.80)-(3.82)), :mod:`.studies` (the gain of each design per arm, the proof step in a weighted
norm); docs/lemma3.md. Theorem 7 on the dual-Panda beam, which needs the analysis package too,
is in :mod:`coop_pin.experiments`.
"""

from coop_pin.robust.model_errors import ModelErrorTerms, error_terms, model_error_terms
from coop_pin.robust.uncertain_models import (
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
