"""Theorem 7's linearized object dynamics (3.83) when the end-effector inertias are the arms'
own task-space inertias ``M^Lambda_i`` (2.10) instead of isotropic virtual masses.

:func:`coop_pin.analysis.apparent_dynamics` builds Theorem 5's M, D, K for virtual masses
``m_i I``, ``J_i``; a compliance law without inertia shaping leaves the full, coupled 6 x 6
``M^Lambda_i`` at each grasp, so :func:`hold_dynamics` replaces M by
``M_o + sum G_i M^Lambda_i G_i^T`` (``G_i = [[I, 0], [S(r_i), I]]``, (2.45): the kinetic
energy of object plus rigidly attached EE inertias, proof of Theorem 5) and keeps D and K
from the analysis package. The ultimate bound itself is
:func:`coop_pin.analysis.ultimate_bound`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from coop_pin.analysis import ApparentDynamics, apparent_dynamics, block_gains
from coop_pin.model.grasp import grasp_blocks, grasp_congruence
from coop_pin.model.impedance_params import ImpedanceParams, per_ee_arrays


def hold_dynamics(r, m_o: float, J_o, ee_inertias, impedance: ImpedanceParams) -> ApparentDynamics:
    """M, D, K of (3.83) for object mass ``m_o`` (kg), inertia ``J_o`` (3, 3, world axes, COM)
    and full EE inertias ``ee_inertias`` (N, 6, 6) at the grasps ``r`` (N, 3).

    Every EE has the damping and stiffness of ``impedance`` (D (3.37), K (3.39)); its virtual
    inertia is not used, the arms' ``ee_inertias`` take its place in M."""
    r = np.asarray(r, dtype=float)
    virtual = apparent_dynamics(r, **per_ee_arrays([impedance] * len(r)), m_o=m_o, J_o=J_o)
    M = grasp_congruence(grasp_blocks(r), np.asarray(ee_inertias, dtype=float))   # sum G_i M_i G_i^T
    M[:3, :3] += m_o * np.eye(3)
    M[3:, 3:] += J_o
    return ApparentDynamics(M, virtual.D, virtual.K)


@dataclass(frozen=True)
class PeakGains:
    """Theorem 7's bound is linear in the disturbance bounds: ``||dp|| <= g[0, 0] F + g[0, 1] T``,
    ``||dtheta|| <= g[1, 0] F + g[1, 1] T`` (m/N, m/(N m); rad/N, rad/(N m))."""

    g: np.ndarray

    def bound(self, force: float, torque: float) -> tuple[float, float]:
        """(position m, rotation rad) bounds for ``||f_Sigma|| <= force``, ``||t_Sigma|| <= torque``."""
        p, r = self.g @ np.array([force, torque])
        return float(p), float(r)


#: decay times of the impulse response integrated by :func:`peak_gains` (and by the per-axis gains
#: :func:`coop_pin.analysis.axis_gains` of docs/lemma3.md section 7)
HORIZON_DECAYS = 12.0


def peak_gains(dyn: ApparentDynamics, horizon_decays: float = HORIZON_DECAYS) -> PeakGains:
    """The four gains of :func:`coop_pin.analysis.ultimate_bound` (:func:`coop_pin.analysis.block_gains`).

    ``horizon_decays = 12`` (the analysis default is 40) leaves a tail below ``e^-12`` of the
    impulse response: the grasped arms' small rotational task inertia makes (3.83) stiff
    (|eig| ~ 250 1/s for the Panda beam) and the analysis integrator's step count scales with
    ``horizon_decays |eig|_max / decay``.
    """
    return PeakGains(block_gains(dyn, horizon_decays)[0])
