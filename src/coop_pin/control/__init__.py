"""Cooperative force/motion control (thesis sections 2.1, 3.2, 3.3, 3.6).

- :mod:`.impedance_laws`: task-space impedance (2.11) in the generic form (2.20)-(2.22), stiffness (2.16);
- :mod:`.feedback_linearization`: joint-space feedback linearization (2.5) and PD (2.7);
- :mod:`.position_impedance`: position-based impedance (2.11) + (2.17) + (2.5)/(2.7);
- :mod:`.task_space_tracking`: task-space tracking (2.23) with M^Lambda;
- :mod:`.coordination`: inverse object dynamics (2.25), load distribution (3.16)/(3.25),
  kinematic coordination (3.32), internal wrench command (3.84)/(3.87);
- :mod:`.loop`: the discrete-time closed loop on :class:`coop_pin.sim.simulator.Simulator`.
"""

from coop_pin.control.coordination import (
    ObjectCoordinator,
    desired_object_wrench,
    distribute_object_wrench,
    internal_wrench_command,
)
from coop_pin.control.feedback_linearization import JointGains, feedback_linearization, joint_pd
from coop_pin.control.impedance_laws import (
    PoseError,
    impedance_acceleration,
    impedance_sigma,
    kinematic_wrench,
    pose_error,
    stiffness_wrench,
)
from coop_pin.control.position_impedance import NullspacePosture, PositionBasedImpedance
from coop_pin.control.signals import ArmMeasurement, ArmSetpoint
from coop_pin.control.task_space_tracking import TaskGains, TaskSpaceTracking
from coop_pin.model.impedance_params import ImpedanceParams

__all__ = [
    "ArmMeasurement", "ArmSetpoint", "ImpedanceParams", "JointGains", "NullspacePosture", "ObjectCoordinator",
    "PoseError", "PositionBasedImpedance", "TaskGains", "TaskSpaceTracking",
    "desired_object_wrench", "feedback_linearization", "impedance_acceleration", "impedance_sigma",
    "internal_wrench_command", "joint_pd", "kinematic_wrench", "distribute_object_wrench",
    "pose_error", "stiffness_wrench",
]
