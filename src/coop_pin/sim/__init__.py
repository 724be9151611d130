"""Time integration: the one integrator module (:mod:`.integrators`), the closed chain's Simulator,
trajectories and their files."""

from coop_pin.model.errors import DriftError
from coop_pin.sim.simulator import Simulator, simulate
from coop_pin.sim.trajectory import Trajectory

__all__ = ["DriftError", "Simulator", "Trajectory", "simulate"]
