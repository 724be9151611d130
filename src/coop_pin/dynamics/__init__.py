"""Cooperative closed-chain dynamics: one entry point, three independent formulations.

- ``"gauss"``: task-space Gauss principle (2.46)-(2.47), structured O(N) solve (:mod:`.gauss`, the
  reference; :mod:`.compiled`, the C++ kernel, used where ``coop_pin.kernels.compiled("gauss")``;
  :mod:`.batched_gauss`, B states per call);
- ``"kkt"``: the joint-space closed-chain DAE (2.58)-(2.61), dense KKT solve (:mod:`.kkt`);
- ``"pinocchio"``: Pinocchio's ``constraintDynamics`` on one combined model (:mod:`.pinocchio_ref`).

:func:`dynamics_derivatives` (:mod:`.derivatives`) gives the Gauss values and their exact partials.

:func:`constrained_dynamics` (:mod:`.solve`) checks the input and dispatches;
:class:`CooperativeSystem` (:mod:`.system`) is the closed chain with these dynamics.
"""

from coop_pin.dynamics.batched_gauss import gauss_batch
from coop_pin.dynamics.closed_chain_terms import ChainTerms, ObjectTerms, chain_terms
from coop_pin.dynamics.derivatives import dynamics_derivatives, dynamics_derivatives_batch
from coop_pin.dynamics.gauss import (
                                     gauss_dynamics,
                                     interaction_wrenches_dense,
                                     interaction_wrenches_lemma1,
                                     solve_object_level,
)
from coop_pin.dynamics.kkt import kkt_dynamics
from coop_pin.dynamics.object_level_model import ObjectLevelModel, ObjectState
from coop_pin.dynamics.pinocchio_ref import pinocchio_dynamics
from coop_pin.dynamics.records import ConstrainedDynamics, DynamicsDerivatives, GaussBatchResult, ObjectLevelResult
from coop_pin.dynamics.regularity import check_regular_arms
from coop_pin.dynamics.solve import (
                                     METHODS,
                                     check_baumgarte,
                                     check_object_wrench,
                                     constrained_dynamics,
                                     stacked_dynamics,
                                     stacked_inputs,
)
from coop_pin.dynamics.stack import ArmStack, stack_for
from coop_pin.dynamics.system import CooperativeSystem, load_scenario, scenario_from_text

__all__ = [
    "METHODS", "ArmStack", "ChainTerms", "ConstrainedDynamics", "CooperativeSystem", "DynamicsDerivatives",
    "GaussBatchResult", "ObjectLevelModel", "ObjectLevelResult", "ObjectState", "ObjectTerms", "chain_terms",
    "check_baumgarte", "check_object_wrench", "check_regular_arms", "constrained_dynamics", "dynamics_derivatives",
    "dynamics_derivatives_batch", "gauss_batch", "gauss_dynamics", "interaction_wrenches_dense",
    "interaction_wrenches_lemma1", "kkt_dynamics", "load_scenario", "pinocchio_dynamics", "scenario_from_text",
    "solve_object_level", "stack_for", "stacked_dynamics", "stacked_inputs",
]
