"""The cooperative system: the closed chain of :mod:`coop_pin.model.system` with its dynamics.

Defined here, where the dynamics are visible, so that ``system.constrained_dynamics(...)``
needs no import from the model layer upward.
"""

from __future__ import annotations

from coop_pin.dynamics.derivatives import dynamics_derivatives
from coop_pin.dynamics.solve import constrained_dynamics
from coop_pin.model.scenario import parse_scenario, read_scenario
from coop_pin.model.system import ClosedChain


class CooperativeSystem(ClosedChain):
    """N arms, one object, N rigid grasps (Assumption 2), with the closed-chain dynamics.

    Parameters are those of :class:`~coop_pin.model.system.ClosedChain`.
    """

    def constrained_dynamics(self, q, v, tau, method: str = "gauss", **options):
        """Closed-chain accelerations and EE wrenches; see :func:`coop_pin.dynamics.constrained_dynamics`.

        ``method`` is ``"gauss"`` (2.47), ``"kkt"`` (2.58) or ``"pinocchio"``; returns a
        :class:`~coop_pin.dynamics.ConstrainedDynamics`.
        """
        return constrained_dynamics(self, q, v, tau, method=method, **options)

    def dynamics_derivatives(self, q, v, tau, baumgarte=None, object_wrench=None):
        """Values of the Gauss dynamics (2.47) and their partials w.r.t. the stacked joint positions,
        velocities and torques; see :func:`coop_pin.dynamics.dynamics_derivatives`. Returns a
        :class:`~coop_pin.dynamics.DynamicsDerivatives`."""
        return dynamics_derivatives(self, q, v, tau, baumgarte=baumgarte, object_wrench=object_wrench)


def load_scenario(ref, **urdf) -> CooperativeSystem:
    """Read a scenario, a TOML file's path or a shipped name (``"dual_panda_beam"``, see
    ``coop-pin scenarios``), into a :class:`CooperativeSystem` with its chain closed.

    See :func:`coop_pin.model.scenario.read_scenario` for the errors and ``urdf_dirs`` /
    ``urdf_sha256`` / ``mesh_sha256``, and ``docs/scenarios.md`` for the format.
    """
    return read_scenario(ref, CooperativeSystem, **urdf)


def scenario_from_text(text: str, source: str = "<text>", folder=None, **urdf) -> CooperativeSystem:
    """A :class:`CooperativeSystem` from a scenario's TOML text (e.g. the one a trajectory file
    embeds); ``source`` names it in errors, a relative ``object.mesh`` is read from ``folder``
    (default ``source``'s). See :func:`coop_pin.model.scenario.parse_scenario` (also for
    ``urdf_dirs`` and ``urdf_sha256``)."""
    return parse_scenario(text, source, CooperativeSystem, folder=folder, **urdf)
