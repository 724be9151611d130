"""coop_pin: dynamics, control and analysis of several robot arms rigidly holding one object.

Implements, on real arm models from example-robot-data through Pinocchio, the system of the
thesis "Cooperative multi-robot manipulation under uncertain kinematic grasp parameters".
Equation numbers in docstrings, e.g. "(2.47)", refer to it.
"""

from .arm import Arm, ArmTerms, IKResult, SingularPoseError
from .robots import ROBOTS
from .scenario import ScenarioError, load_scenario
from .system import CooperativeSystem, RigidObject, UnreachableGraspError
from .simulate import Simulator, Trajectory

__all__ = [
    "Arm", "ArmTerms", "IKResult", "SingularPoseError", "ROBOTS", "ScenarioError", "load_scenario",
    "CooperativeSystem", "RigidObject", "UnreachableGraspError", "Simulator", "Trajectory",
]
__version__ = "0.1.0"
