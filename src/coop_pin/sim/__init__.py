"""Time integration: the one integrator module (:mod:`.integrators`), the closed chain's Simulator,
the object-level ODE's simulation (:mod:`.object_level_stepping`), trajectories and their files."""

from coop_pin.model.errors import DriftError
from coop_pin.sim.object_level_stepping import ObjectLevelRun, object_level_step, simulate_object_level
from coop_pin.sim.simulator import Simulator, simulate
from coop_pin.sim.trajectory import Trajectory

__all__ = ["DriftError", "ObjectLevelRun", "Simulator", "Trajectory", "object_level_step", "simulate",
           "simulate_object_level"]
