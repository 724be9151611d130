"""Chapter 4 in SE(2): force/velocity model (4.41)-(4.49), kinematic controller (4.50)-(4.51),
grasp estimators (4.57)-(4.60), (4.77)-(4.79) and the adaptive scheme of Theorem 9 / 4.4.5."""

from coop_pin.estimation.planar.adaptive import DEFAULT_ESTIMATOR, ESTIMATORS, AdaptiveCooperation, AdaptiveRun
from coop_pin.estimation.planar.controller import desired_ee_twists
from coop_pin.estimation.planar.estimators import (
    PlanarMeasurement,
    ThesisEstimator,
    VelocityRegressionEstimator,
    velocity_regressor,
)
from coop_pin.estimation.planar.kinematics import (
    constraint_matrix,
    force_matrix,
    rot2,
    s_op,
    twist_transform,
    unit_vector,
)
from coop_pin.estimation.planar.model import PlanarResponse, force_velocity_response

__all__ = [
    "AdaptiveCooperation", "AdaptiveRun", "DEFAULT_ESTIMATOR", "ESTIMATORS", "desired_ee_twists",
    "PlanarMeasurement", "ThesisEstimator", "VelocityRegressionEstimator", "velocity_regressor",
    "constraint_matrix", "force_matrix", "rot2", "s_op", "twist_transform", "unit_vector",
    "PlanarResponse", "force_velocity_response",
]
