"""Time integration of the closed chain: integrators, the Simulator, trajectories and their files."""

from coop_pin.model.errors import DriftError
from coop_pin.sim.simulator import Simulator, simulate
from coop_pin.sim.trajectory import Trajectory

__all__ = ["DriftError", "Simulator", "Trajectory", "simulate"]
