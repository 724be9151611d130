"""Time integration of the closed chain: integrators, the Simulator, trajectories and their files."""

from coop_pin.sim.simulator import DriftError, Simulator, simulate
from coop_pin.sim.trajectory import Trajectory

__all__ = ["DriftError", "Simulator", "Trajectory", "simulate"]
