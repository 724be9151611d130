"""coop_pin: dynamics, control and analysis of several robot arms rigidly holding one object.

Implements, on real arm models from example-robot-data through Pinocchio, the system of the
thesis "Cooperative multi-robot manipulation under uncertain kinematic grasp parameters".
Equation numbers in docstrings, e.g. "(2.47)", refer to it.

Layers, each importing only those below it: :mod:`coop_pin.kernels` (the compiled extension
and the switch to the Python references) < :mod:`coop_pin.model` (robots, arms, scenarios,
the closed chain's kinematics) < :mod:`coop_pin.dynamics` < :mod:`coop_pin.sim` <
:mod:`coop_pin.control` < :mod:`coop_pin.analysis` / :mod:`coop_pin.robust` /
:mod:`coop_pin.estimation` < :mod:`coop_pin.experiments` < :mod:`coop_pin.interop` <
:mod:`coop_pin.viz`, :mod:`coop_pin.cli`.
"""

from coop_pin.dynamics.system import CooperativeSystem, load_scenario
from coop_pin.kernels import reference
from coop_pin.model.arm import Arm, ArmTerms
from coop_pin.model.errors import (
                                   CoopPinError,
                                   CoopPinWarning,
                                   DriftError,
                                   FileFormatError,
                                   InputError,
                                   MeshError,
                                   ModelMismatchError,
                                   ScenarioError,
                                   ServerStartError,
                                   SingularPoseError,
                                   UnreachableGraspError,
                                   UnreachableTaskError,
)
from coop_pin.model.ik import IKResult
from coop_pin.model.robots import ROBOTS
from coop_pin.model.system import ClosedChain, RigidObject
from coop_pin.model.version import VERSION
from coop_pin.sim.simulator import Simulator
from coop_pin.sim.trajectory import Trajectory

__all__ = [
    "Arm", "ArmTerms", "ClosedChain", "CooperativeSystem", "CoopPinError", "CoopPinWarning", "DriftError",
    "FileFormatError", "IKResult", "InputError", "MeshError", "ModelMismatchError", "ROBOTS", "RigidObject",
    "ScenarioError", "ServerStartError",
    "Simulator", "SingularPoseError", "Trajectory", "UnreachableGraspError", "UnreachableTaskError", "load_scenario",
    "reference",
]
__version__ = VERSION
